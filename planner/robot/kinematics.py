"""Planar leg kinematics of the 7-link sagittal model (paper §III, §IV.A-C).

Written once for floats, numpy arrays and CasADi symbols: every function takes its
math from :func:`backend_for`, which picks CasADi when any argument is a CasADi type
and numpy otherwise. Reach checks (which need concrete numbers) are done only on
numeric input; on symbols they are the optimiser's constraints.

Conventions (plan contract): x forward, z up; absolute link angles phi are
counter-clockwise positive in the x-z drawing; a link frame rotated by phi maps a local
point (px, pz) to origin + R(phi) (px, pz). A leg pointing straight down has phi = 0;
a thigh with the knee in front of the hip has phi_thigh > 0. Joint angles as the robot
reads them (pitch about +y): hip = phi_trunk - phi_thigh, knee = phi_thigh - phi_shank,
ankle = phi_shank - phi_foot (half-sitting: -26, +50, -24 deg).
"""

from __future__ import annotations

import types
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from planner.robot.model import Link, RobotModel

Num = Any  # float | np.ndarray | casadi.SX | casadi.MX


class KinematicsError(ValueError):
    """A kinematic target out of the leg's reach: at sample ``sample`` (index into the
    flattened input; 0 for a single pose) the hip-ankle ``distance`` (m)."""

    def __init__(self, message: str, sample: int = 0, distance: float = float("nan")):
        super().__init__(message)
        self.sample = sample
        self.distance = distance


def _is_casadi(x: object) -> bool:
    return type(x).__module__.startswith("casadi")


# The numpy namespace is one constant, the CasADi one built once on first use: every
# kinematic call asks for one (thousands per plan), so neither is rebuilt per call.
_NUMPY = types.SimpleNamespace(
    sin=np.sin, cos=np.cos, atan2=np.arctan2, acos=np.arccos, sqrt=np.sqrt, symbolic=False
)


@lru_cache(maxsize=1)
def _casadi() -> types.SimpleNamespace:
    import casadi as ca

    def acos(c: Any) -> Any:
        # acos(c) for |c| <= 1 (to 1e-6 rad where the leg is within 1e-12 of straight),
        # and finite with finite derivatives beyond: an optimiser's trial point that
        # overstretches a leg would otherwise give NaN (values and derivatives), which
        # cuts its steps; its own reach rows bring it back.
        return ca.atan2(ca.sqrt(ca.fmax(1.0 - c * c, 1e-12)), c)

    return types.SimpleNamespace(
        sin=ca.sin, cos=ca.cos, atan2=ca.atan2, acos=acos, sqrt=ca.sqrt, symbolic=True
    )


def backend_for(*xs: object) -> types.SimpleNamespace:
    """The math namespace for these arguments: CasADi if any is symbolic, else numpy
    (shared namespaces: callers only read them)."""
    for x in xs:
        if _is_casadi(x):
            return _casadi()
    return _NUMPY


def rotate(phi: Num, px: Num, pz: Num) -> tuple[Num, Num]:
    """R(phi) (px, pz): a link-frame vector in world axes."""
    b = backend_for(phi, px, pz)
    c, s = b.cos(phi), b.sin(phi)
    return c * px - s * pz, s * px + c * pz


def frame_point(ox: Num, oz: Num, phi: Num, px: Num, pz: Num) -> tuple[Num, Num]:
    """World position of the link-frame point (px, pz) of a link at origin (ox, oz), angle phi."""
    rx, rz = rotate(phi, px, pz)
    return ox + rx, oz + rz


@dataclass(frozen=True)
class LegAngles:
    thigh: Num  # rad, absolute
    shank: Num  # rad, absolute
    foot: Num  # rad, absolute (the foot pitch)


@dataclass(frozen=True)
class LegJoints:
    hip: Num  # rad, robot pitch reading
    knee: Num  # rad
    ankle: Num  # rad


def joints_from_angles(trunk: Num, leg: LegAngles) -> LegJoints:
    return LegJoints(hip=trunk - leg.thigh, knee=leg.thigh - leg.shank, ankle=leg.shank - leg.foot)


def angles_from_joints(trunk: Num, j: LegJoints) -> LegAngles:
    thigh = trunk - j.hip
    shank = thigh - j.knee
    return LegAngles(thigh=thigh, shank=shank, foot=shank - j.ankle)


def leg_ik(
    robot: RobotModel,
    hip_x: Num,
    hip_z: Num,
    ankle_x: Num,
    ankle_z: Num,
    foot: Num,
    clip: bool = False,
) -> LegAngles:
    """Hip and ankle positions (m) and foot pitch (rad) -> absolute leg angles, knee forward.

    Law of cosines in the hip-ankle triangle: with the hip-to-ankle direction
    d = D (sin a, -cos a), the thigh sits at a + beta and the shank at a - gamma, so the
    knee (beta + gamma) always bends forward. Raises KinematicsError (numeric input) when
    the ankle is farther than the leg's reach or closer than |L_u - L_l|, unless ``clip``
    (searches that mask such candidates themselves): then the leg is solved at the
    nearest reachable distance.
    """
    b = backend_for(hip_x, hip_z, ankle_x, ankle_z, foot)
    lu, ll = robot.thigh_length, robot.shank_length
    dx, dz = ankle_x - hip_x, ankle_z - hip_z
    d2 = dx * dx + dz * dz
    if not b.symbolic and clip:
        d2 = _clamp(d2, (abs(lu - ll) + 1e-9) ** 2, (lu + ll) ** 2)
    elif not b.symbolic:
        d = np.sqrt(np.asarray(d2, dtype=float))
        bad = (d > lu + ll + 1e-12) | (d < abs(lu - ll) + 1e-9)
        if np.any(bad):
            k = int(np.flatnonzero(np.atleast_1d(bad))[0])
            dk = float(np.atleast_1d(d)[k])
            raise KinematicsError(
                f"ankle out of reach at sample {k}: hip-ankle distance {dk:.4f} m, leg reach "
                f"{lu + ll:.4f} m (the knee would have to overstretch)"
                if dk > lu + ll
                else f"ankle too close to the hip at sample {k}: {dk:.4f} m",
                k,
                dk,
            )
        d2 = np.minimum(d2, (lu + ll) ** 2)
    d = b.sqrt(d2)
    a = b.atan2(dx, -dz)
    beta = b.acos(_clip(b, (lu * lu + d2 - ll * ll) / (2 * lu * d)))
    gamma = b.acos(_clip(b, (ll * ll + d2 - lu * lu) / (2 * ll * d)))
    return LegAngles(thigh=a + beta, shank=a - gamma, foot=foot)


def _clip(b: types.SimpleNamespace, c: Num) -> Num:
    # Round-off can push |cos| a hair above 1 on a straight leg; the symbolic acos of
    # the CasADi namespace is defined beyond (see _casadi).
    return c if b.symbolic else _clamp(c, -1.0, 1.0)


def _clamp(x: Num, lo: float, hi: float) -> Num:
    # What np.clip computes (the same values), without its Python-level overhead: leg_ik
    # runs about a thousand times per plan, often on a single pose, where np.clip costs
    # 13 us against 3 us.
    return np.minimum(np.maximum(x, lo), hi)


def leg_fk(
    robot: RobotModel, hip_x: Num, hip_z: Num, leg: LegAngles
) -> tuple[tuple[Num, Num], tuple[Num, Num]]:
    """Knee and ankle positions (m) from the hip position and absolute leg angles."""
    knee = frame_point(hip_x, hip_z, leg.thigh, 0.0, -robot.thigh_length)
    ankle = frame_point(knee[0], knee[1], leg.shank, 0.0, -robot.shank_length)
    return knee, ankle


@dataclass(frozen=True)
class Pose:
    """The configuration of the 7-link model (each field a float, array or symbol)."""

    hip_x: Num  # m
    hip_z: Num  # m
    trunk: Num  # rad, trunk pitch (absolute angle)
    left: LegAngles
    right: LegAngles


@dataclass(frozen=True)
class LinkState:
    """One link's pose: frame origin, angle and the link's inertial data."""

    name: str
    origin_x: Num  # m
    origin_z: Num  # m
    phi: Num  # rad
    link: Link

    def com(self) -> tuple[Num, Num]:
        return frame_point(self.origin_x, self.origin_z, self.phi, *self.link.com)

    def point(self, px: Num, pz: Num) -> tuple[Num, Num]:
        return frame_point(self.origin_x, self.origin_z, self.phi, px, pz)


def link_states(robot: RobotModel, pose: Pose) -> list[LinkState]:
    """The 7 links (trunk, then thigh, shank, foot of the left and of the right leg)."""
    ln = robot.links
    out = [LinkState("trunk", pose.hip_x, pose.hip_z, pose.trunk, ln.trunk)]
    for side, leg in (("left", pose.left), ("right", pose.right)):
        knee, ankle = leg_fk(robot, pose.hip_x, pose.hip_z, leg)
        out += [
            LinkState(f"{side}_thigh", pose.hip_x, pose.hip_z, leg.thigh, ln.thigh),
            LinkState(f"{side}_shank", knee[0], knee[1], leg.shank, ln.shank),
            LinkState(f"{side}_foot", ankle[0], ankle[1], leg.foot, ln.foot),
        ]
    return out


def center_of_mass(robot: RobotModel, pose: Pose) -> tuple[Num, Num]:
    """Whole-body CoG (m)."""
    sx: Num = 0.0
    sz: Num = 0.0
    for ls in link_states(robot, pose):
        cx, cz = ls.com()
        sx = sx + ls.link.mass * cx
        sz = sz + ls.link.mass * cz
    m = robot.total_mass
    return sx / m, sz / m


def outline_world(ls: LinkState, outline: tuple[tuple[float, float], ...]) -> list[tuple[Num, Num]]:
    """World positions of a link's outline points."""
    return [ls.point(px, pz) for px, pz in outline]
