"""The frontal plane's two loops (paper §III, Fig. 2, in y): the lateral cart-table's CoG,
the lateral multibody ZMP of the 3-D legs, and the second preview loop on ΔZMP_y
(issue 27 item 3 groundwork; not yet in the plan document).

On a planned sagittal motion (hip x, z, trunk pitch, each ankle's x, z and pitch): the
pelvis is placed at the lateral cart-table's CoG (loop 1; the robot is symmetric, so its
standing CoG is above the pelvis centre in y), each ankle on its side of the walking line,
the legs solved in 3-D (:mod:`planner.robot.legs3d`: the robot's six joints, soles flat
sideways), and the lateral multibody ZMP

    p_y = [Σ m_i (z̈_i + g) y_i − Σ m_i ÿ_i z_i + Σ I_i ψ̈_i] / Σ m_i (z̈_i + g)

(the moment balance about x at the ZMP, as :mod:`planner.robot.multibody`'s about y) with
ψ each leg link's roll, the tilt of its leg's plane (the soles and the trunk do not roll),
and I_i the link's sagittal inertia: the rods' roll inertia about their CoM is theirs (a
stand-in where the model gives one inertia per link). ΔZMP_y through the preview servo
gives Δy (:func:`planner.chain.second_loop.second_loop`), added to the pelvis, and the
multibody ZMP is computed again.

The swayed leg reaches farther in 3-D than in its sagittal projection (its plane is
tilted): where the sagittal plan has a leg nearly straight, the 3-D leg cannot reach, and
the inverse kinematics solves it straight; ``overreach`` says by how much (the sagittal
planning must use the 3-D distance: issue 27 item 4).
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.chain.footholds import Gait
from planner.chain.lateral import ankle_y, apart, lateral_zmp_reference
from planner.chain.motion import Motion
from planner.chain.preview import PreviewGains, preview
from planner.chain.second_loop import second_loop
from planner.problem import Side, other
from planner.robot.dynamics3d import Body, Leg3D, leg3d, trunk_body
from planner.robot.frontal import Frontal
from planner.robot.legs3d import LegJoints3D, leg_ik
from planner.robot.model import G, RobotModel
from planner.robot.multibody import second_derivative


@dataclass(frozen=True)
class LateralLoops:
    zmp_ref: np.ndarray  # m, the lateral ZMP reference
    pelvis_first: np.ndarray  # m, the pelvis y after loop 1 (the cart-table CoG)
    zmp_first: np.ndarray  # m, the lateral multibody ZMP of loop 1's motion
    pelvis: np.ndarray  # m, the pelvis y after loop 2
    zmp: np.ndarray  # m, the lateral multibody ZMP after loop 2
    legs: Legs3D  # the legs solved on that pelvis
    bodies: dict[str, Leg3D]  # per side, those legs' links (planner.robot.dynamics3d)
    trunk: Body  # the trunk on that pelvis
    overreach: float  # m, the most a 3-D leg lacked to reach its ankle (0: none)

    @property
    def hip_roll(self) -> dict[str, np.ndarray]:  # rad, per side, after loop 2
        return {s: q.hip_roll for s, q in self.legs.joints.items()}

    @property
    def ankle_roll(self) -> dict[str, np.ndarray]:  # rad
        return {s: q.ankle_roll for s, q in self.legs.joints.items()}

    @property
    def hip_yaw(self) -> dict[str, np.ndarray]:  # rad
        return {s: q.hip_yaw for s, q in self.legs.joints.items()}


@dataclass(frozen=True)
class Legs3D:
    """A sagittal motion's legs in 3-D: the pelvis (n, 3), each hip joint and ankle (n, 3),
    and each leg's six joints (the feet beside the walking line)."""

    pelvis: np.ndarray
    hips: dict[str, np.ndarray]
    ankles: dict[str, np.ndarray]
    joints: dict[str, LegJoints3D]


def motion_ankle_y(
    robot: RobotModel, frontal: Frontal, m: Motion, side: Side, pelvis_y: np.ndarray
) -> np.ndarray:
    """The ``side`` ankle's lateral place (m) per sample of the sagittal motion ``m`` with
    the pelvis at ``pelvis_y``: :func:`planner.chain.lateral.ankle_y`, the soles' clearance
    in x from the motion's feet (:func:`planner.chain.lateral.apart`)."""
    f = m.foot(side)
    T = float(m.t[1] - m.t[0]) if m.t.size > 1 else 1.0
    clear = apart(f.x - m.foot(other(side)).x, robot.foot.heel, robot.foot.toe, T)
    return ankle_y(frontal, side, f.support, pelvis_y, clear)


def legs_3d(robot: RobotModel, frontal: Frontal, m: Motion, pelvis_y: np.ndarray) -> Legs3D:
    """Both legs solved in 3-D (:func:`planner.robot.legs3d.leg_ik`) with the pelvis at
    ``pelvis_y`` and each ankle at its lateral place (:func:`planner.chain.lateral.ankle_y`:
    the swing ankles toward the walking line, under their hips where the feet are apart)."""
    pelvis = np.stack([m.hip_x, pelvis_y, m.hip_z], axis=1)
    hips, ankles, joints = {}, {}, {}
    for side in ("left", "right"):
        f = m.foot(side)
        hips[side] = pelvis + np.array([0.0, frontal.hip_y(side), 0.0])
        y = motion_ankle_y(robot, frontal, m, side, pelvis_y)
        ankles[side] = np.stack([f.x, y, f.z], axis=1)
        joints[side] = leg_ik(robot, m.trunk, hips[side], ankles[side], f.pitch)
    return Legs3D(pelvis, hips, ankles, joints)


@dataclass(frozen=True)
class _Solved:
    """The motion in 3-D with one pelvis: its lateral multibody ZMP and what gave it."""

    zmp: np.ndarray  # m
    legs: Legs3D
    bodies: dict[str, Leg3D]
    trunk: Body
    overreach: float  # m


def _lateral_zmp(
    robot: RobotModel, frontal: Frontal, m: Motion, pelvis_y: np.ndarray, T: float
) -> _Solved:
    """The lateral multibody ZMP of the motion with the pelvis at ``pelvis_y``, the legs
    and their links, and the largest overreach (m)."""
    n = m.t.size
    legs = legs_3d(robot, frontal, m, pelvis_y)
    # the bodies of planner.robot.dynamics3d; the roll of each leg link is its leg plane's
    # tilt, the trunk's and the soles' none
    trunk = trunk_body(robot, m.trunk, legs.pelvis)
    bodies, rolls = [trunk], [np.zeros(n)]
    links: dict[str, Leg3D] = {}
    over = 0.0
    for side in ("left", "right"):
        hip, ankle, q = legs.hips[side], legs.ankles[side], legs.joints[side]
        d = np.linalg.norm(ankle - hip, axis=1)
        over = max(over, float((d - robot.leg_reach).max()))
        leg = leg3d(robot, m.trunk, hip, q)
        # continuous in time where a folded leg lifts its ankle above the hip
        tilt = np.unwrap(np.arctan2(leg.ankle[:, 1] - hip[:, 1], hip[:, 2] - leg.ankle[:, 2]))
        bodies += leg.bodies
        rolls += [tilt, tilt, np.zeros(n)]
        links[side] = leg
    num = np.zeros(n)
    den = np.zeros(n)
    for b, roll in zip(bodies, rolls, strict=True):
        c = b.com
        acc = second_derivative(np.stack([c[:, 1], c[:, 2], roll], axis=1), T)
        fz = b.mass * (acc[:, 1] + G)
        num += fz * c[:, 1] - b.mass * acc[:, 0] * c[:, 2] + b.inertia[0, 0] * acc[:, 2]
        den += fz
    return _Solved(num / den, legs, links, trunk, max(over, 0.0))


# The last results by their inputs: the second stage computes the loops on its last
# motion (its 3-D rows, planner.optimisation.solve.lateral_parts) and the checks again
# on the same motion (planner.checks.frontal.lateral_plan), 0.1 s each; an atlas's warm
# start that needs no iteration did it three times. Keyed by the identity of the robot,
# gains and gait (each entry holds them, so no other object can take their ids) and a
# digest of the motion's every sample.
_RECENT: OrderedDict[tuple[Any, ...], tuple[Any, ...]] = OrderedDict()
_RECENT_SIZE = 4
_RECENT_LOCK = threading.Lock()


def _digest(m: Motion) -> bytes:
    h = hashlib.blake2b(digest_size=16)
    for a in (m.t, m.hip_x, m.hip_z, m.trunk):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    for f in (m.left, m.right):
        for a in (f.x, f.z, f.pitch):
            h.update(np.ascontiguousarray(a, dtype=float).tobytes())
        h.update(np.ascontiguousarray(f.support, dtype=bool).tobytes())
    return h.digest()


def lateral_loops(
    robot: RobotModel,
    frontal: Frontal,
    gains: PreviewGains,
    gait: Gait,
    m: Motion,
    extra: int = 2,
) -> LateralLoops:
    """Loop 1, the lateral multibody ZMP, loop 2 and the ZMP again (the module docstring),
    then ``extra`` loops more on what is left. On the paper's executable plan the largest
    lateral error is 3.5 cm after loop 1, 1.3 cm after loop 2, 0.47 and 0.17 cm after
    one and two more (Kajita 2003: 0.4 cm after the second loop, on plain walking).
    The same inputs again give the same result, from the last few kept."""
    key = (id(robot), id(frontal), id(gains), id(gait), extra, _digest(m))
    with _RECENT_LOCK:
        hit = _RECENT.get(key)
        if hit is not None:
            _RECENT.move_to_end(key)
            return hit[-1]  # type: ignore[no-any-return]
    out = _loops(robot, frontal, gains, gait, m, extra)
    with _RECENT_LOCK:
        _RECENT[key] = (robot, frontal, gains, gait, out)
        while len(_RECENT) > _RECENT_SIZE:
            _RECENT.popitem(last=False)
    return out


def _loops(
    robot: RobotModel,
    frontal: Frontal,
    gains: PreviewGains,
    gait: Gait,
    m: Motion,
    extra: int,
) -> LateralLoops:
    T = gains.T
    ref = lateral_zmp_reference(gait, frontal, m.t)
    y1 = preview(gains, ref).x
    zmp1 = _lateral_zmp(robot, frontal, m, y1, T).zmp
    y2, zmp2 = y1, zmp1
    for _ in range(1 + extra):  # each: ΔZMP_y through the servo, added to the pelvis
        y2 = y2 + second_loop(gains, ref, zmp2)
        last = _lateral_zmp(robot, frontal, m, y2, T)
        zmp2 = last.zmp
    return LateralLoops(ref, y1, zmp1, y2, zmp2, last.legs, last.bodies, last.trunk, last.overreach)
