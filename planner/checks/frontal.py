"""The plan in 3-D and its checks at every sample (issue 27; contract "The frontal plane").

The sagittal plan (the chain's or the second stage's) is taken into the frontal plane by
the paper's second cart-table (§II, eq. 1 in y–z) and its second preview loop on the
lateral multibody ZMP (:mod:`planner.chain.lateral_loops`); the legs are solved in 3-D
(:mod:`planner.robot.legs3d`) and their torques come from the 3-D inverse dynamics
(:mod:`planner.robot.dynamics3d`). :func:`lateral_plan` gives that motion,
:func:`verify_frontal` refuses it at the first property it breaks:

- the ZMP (``zmp``, ``zmp_y``) inside the support polygon with a positive margin: the
  stance sole's rectangle in single support, the convex hull of both soles in double
  support (the margin is the signed distance to the polygon's edges, inside positive);
- every leg reaching its ankle in 3-D (the swayed leg's plane is tilted, so it is longer
  than its sagittal projection) with the knee bent at least q_min;
- the six joints of each leg (the robot's own: hip yaw, roll, pitch, knee, ankle pitch,
  roll) within their ranges, speed limits and torque limits (the pitch joints' 3-D values:
  the published ones);
- the 3-D legs' x-z outlines (the sagittal model's with the 3-D knee,
  :func:`planner.robot.collision.shift_knee`) outside the safety boundary;
- the soles never overlapping in plan view, the legs never crossing in the frontal plane
  (each knee and ankle of the left leg left of the right leg's), and the support feet
  still in y as well as in x.

With ``limits: "report"`` (research: the chain as it is) the 3-D legs' knee, ranges, limits
and crossing are measured, not enforced; the legs' reach and the ZMP inside the support
polygon are.

The coupling with the sagittal plan is not optimised jointly: the sagittal stages keep
their limits on the sagittal model, and the 3-D motion is checked here (issue 27 item 5,
"decoupled where the coupling is small enough": the figures are in docs/method.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull

from planner.chain.footholds import Gait
from planner.chain.lateral import sole_y
from planner.chain.lateral_loops import lateral_loops
from planner.chain.motion import Motion
from planner.chain.preview import gains_for
from planner.checks.clearance import leg_clearances
from planner.checks.joints import Caps, limit_peaks, range_reason
from planner.checks.support import SIDES
from planner.errors import infeasible
from planner.problem import Problem
from planner.robot.collision import Boundary
from planner.robot.dynamics3d import joint_torques_3d, support_shares, zmp_3d
from planner.robot.frontal import Frontal
from planner.robot.kinematics import Pose, leg_fk
from planner.robot.model import RobotModel

# the document's names of a leg's six joints (the pitch joints keep their sagittal names)
NAMES = {
    "hip_yaw": "hip_yaw",
    "hip_roll": "hip_roll",
    "hip_pitch": "hip",
    "knee": "knee",
    "ankle_pitch": "ankle",
    "ankle_roll": "ankle_roll",
}
LATERAL_JOINTS = ("hip_yaw", "hip_roll", "ankle_roll")
# samples at each end whose second differences are one-sided (planner.robot.multibody):
# the lateral ZMP error is measured inside them, as bench/lateral.py does
EDGE = 6


@dataclass(frozen=True)
class Lateral:
    """A plan's motion in 3-D (``n`` samples)."""

    zmp_ref: np.ndarray  # m, the lateral ZMP reference (zmp_ref_y)
    zmp_first: np.ndarray  # m, the lateral multibody ZMP of loop 1 (zmp_first_loop_y)
    zmp: np.ndarray  # m, after the second loop (zmp_y)
    hip: np.ndarray  # m, the pelvis centre's y
    cog: np.ndarray  # m, the whole body's CoG y
    knees: dict[str, np.ndarray]  # (n, 3) m, per side
    ankles: dict[str, np.ndarray]  # (n, 3) m, per side
    joints: dict[str, np.ndarray]  # rad, "{side}_{name}" for the six joints (NAMES)
    torques: dict[str, np.ndarray]  # N m, the same keys
    foot_y: dict[str, float]  # m, each ankle's lateral place
    overreach: float  # m, the most a 3-D leg lacked to reach its ankle (0: none)


def lateral_plan(problem: Problem, gait: Gait, m: Motion) -> Lateral:
    """The sagittal motion ``m`` in 3-D (the module docstring)."""
    robot, T = problem.robot, problem.sample_time
    frontal = _frontal(robot)
    loops = lateral_loops(robot, frontal, gains_for(problem), gait, m)
    # the legs, links and trunk of the loops' last pass: the motion published
    solved, legs, trunk = loops.legs, loops.bodies, loops.trunk
    bodies = [trunk, *(b for leg in legs.values() for b in leg.bodies)]
    mass = sum(b.mass for b in bodies)
    cog = sum(b.mass * b.com for b in bodies) / mass
    # the ground reaction split by where the ZMP lies between the ankles (dynamics3d); its
    # x that of the 3-D bodies
    zmp = np.stack([zmp_3d(bodies, T)[:, 0], loops.zmp], axis=1)
    ankles = {s: solved.ankles[s][:, :2] for s in SIDES}
    shares = support_shares(zmp, ankles["left"], ankles["right"], m.left.support, m.right.support)
    tau = joint_torques_3d(trunk, legs, zmp, shares, T)
    joints, torques = {}, {}
    for side in SIDES:
        q = solved.joints[side]
        for name, doc in NAMES.items():
            joints[f"{side}_{doc}"] = np.asarray(getattr(q, name), dtype=float)
            torques[f"{side}_{doc}"] = tau[f"{side}_{name}"]
    return Lateral(
        zmp_ref=loops.zmp_ref,
        zmp_first=loops.zmp_first,
        zmp=loops.zmp,
        hip=loops.pelvis,
        cog=np.asarray(cog)[:, 1],
        knees={s: legs[s].knee for s in SIDES},
        ankles={s: legs[s].ankle for s in SIDES},
        joints=joints,
        torques=torques,
        foot_y={s: frontal.foot_y(s) for s in SIDES},
        overreach=loops.overreach,
    )


def _frontal(robot: RobotModel) -> Frontal:
    if robot.frontal is None:  # planner.answer.schemas refuses such a request first
        raise ValueError(f"the robot {robot.name!r} has no lateral numbers")
    return robot.frontal


# The support polygon ----------------------------------------------------------------------
def sole_corners(robot: RobotModel, side: str, x: float) -> np.ndarray:
    """(4, 2) the sole's rectangle in plan view with the ankle at ``x``."""
    assert robot.frontal is not None
    lo, hi = sole_y(side, robot.frontal)  # type: ignore[arg-type]
    x0, x1 = x - robot.foot.heel, x + robot.foot.toe
    return np.array([[x0, lo], [x1, lo], [x1, hi], [x0, hi]])


def support_margin(robot: RobotModel, m: Motion, zx: np.ndarray, zy: np.ndarray) -> np.ndarray:
    """Per sample the signed distance (m) of the ZMP (``zx``, ``zy``) to the support
    polygon's edges: positive inside (the distance to the nearest edge), negative outside
    (the distance to the farthest edge line it is beyond: exact off an edge, less than the
    true distance off a corner). The polygon: the stance sole, or both soles' hull."""
    n = m.t.size
    out = np.empty(n)
    xl, xr = m.left.x, m.right.x
    sl, sr = np.asarray(m.left.support, bool), np.asarray(m.right.support, bool)
    # the support feet stand still, so few distinct polygons: one hull per distinct
    # (left support x, right support x) pair
    off = 1e9  # m: no sole (a sentinel NaN would not compare equal in np.unique)
    key = np.stack([np.where(sl, np.round(xl, 9), off), np.where(sr, np.round(xr, 9), off)], 1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    for u, (a, b) in enumerate(uniq):
        idx = np.flatnonzero(inv.ravel() == u)
        pts = [sole_corners(robot, s, x) for s, x in (("left", a), ("right", b)) if x < off]
        if not pts:
            out[idx] = -np.inf  # no support foot: no polygon (the sagittal check says so)
            continue
        hull = ConvexHull(np.concatenate(pts))
        # equations: n·p + c <= 0 inside, n a unit normal
        d = hull.equations[:, :2] @ np.stack([zx[idx], zy[idx]]) + hull.equations[:, 2:3]
        out[idx] = -d.max(axis=0)
    return out


# The checks -------------------------------------------------------------------------------
def _inner_mask(n: int) -> np.ndarray:
    """The samples whose second differences are central (the torques' accelerations)."""
    mask = np.zeros(n, bool)
    mask[EDGE : n - EDGE] = True
    return mask if n > 2 * EDGE else np.ones(n, bool)


def _limits(
    robot: RobotModel, frontal: Frontal, side: str, name: str
) -> tuple[tuple[float, float], Caps]:
    """A joint's range on ``side`` and its (speed, torque) limits (None: not given)."""
    if name in LATERAL_JOINTS:
        j = frontal.joints[name]
        return j.range(side), (j.speed, j.torque)
    sp, tq = robot.speed_limits, robot.torque_limits
    caps = (None if sp is None else getattr(sp, name), None if tq is None else getattr(tq, name))
    return getattr(robot.joint_limits, name), caps


def knee_shifts(robot: RobotModel, pose: Pose, knees: dict[str, np.ndarray]) -> dict[str, Any]:
    """Per side, (2, n) m: the 3-D knee's x and z less the sagittal model's (``pose``). The
    swayed leg's plane is tilted, so its knee bends less and its projection is compressed:
    up to 8-10 mm in stance and 14-20 mm in swing on the paper's case; the hip joints and
    ankles project where the sagittal ones are."""
    out = {}
    for side in SIDES:
        (kx, kz), _ = leg_fk(robot, pose.hip_x, pose.hip_z, getattr(pose, side))
        out[side] = np.stack([knees[side][:, 0] - kx, knees[side][:, 2] - kz])
    return out


def verify_frontal(
    problem: Problem, m: Motion, lat: Lateral, zmp_x: np.ndarray, pose: Pose
) -> dict[str, Any]:
    """The 3-D motion's properties (the module docstring); raises the first violated one.
    ``zmp_x``: the plan's (sagittal multibody) ``zmp``; ``pose``: its sagittal legs."""
    robot, t, T = problem.robot, m.t, problem.sample_time
    # the legs' true heights: the 3-D legs' x-z outlines clear of the safety boundary
    # (enforced as the sagittal one is, in both modes)
    ob = problem.obstacle
    box = Boundary(ob.distance, ob.distance + ob.width, ob.height)
    cl = leg_clearances(robot, pose, problem.boundary, box, knee_shifts(robot, pose, lat.knees))
    frontal = _frontal(robot)
    margin = support_margin(robot, m, zmp_x, lat.zmp)
    inner = _inner_mask(t.size)
    knees = np.minimum(lat.joints["left_knee"], lat.joints["right_knee"])
    gap = np.minimum(
        lat.knees["left"][:, 1] - lat.knees["right"][:, 1],
        lat.ankles["left"][:, 1] - lat.ankles["right"][:, 1],
    )
    diag: dict[str, Any] = {
        "min_zmp_margin": round(float(margin.min()), 6),
        "max_zmp_error_y": round(float(np.abs(lat.zmp - lat.zmp_ref)[inner].max()), 6),
        "max_zmp_error_first_loop_y": round(
            float(np.abs(lat.zmp_first - lat.zmp_ref)[inner].max()), 6
        ),
        "lateral": {
            "cog_sway": round(float(np.abs(lat.cog).max()), 6),
            "hip_sway": round(float(np.abs(lat.hip).max()), 6),
            "min_knee_angle_3d": round(float(knees.min()), 6),
            "min_leg_gap_y": round(float(gap.min()), 6),
            "max_overreach": round(lat.overreach, 6),
            "min_clearance_3d": round(cl["min_clearance"], 6),
        },
    }
    if cl["hits"].any():
        k = int(np.flatnonzero(cl["hits"])[0])
        raise infeasible(
            f"the 3-D legs would enter the safety boundary (first contact at t = {t[k]:.3f} s):"
            " the swayed leg's knee is not where the sagittal plan put it",
            **diag,
        )
    # the range left farthest (rad); the speed and torque limits through the sagittal
    # checks' own measure (planner.checks.joints.limit_peaks), torques where central
    enforce = problem.limits == "enforce"
    worst_range: tuple[float, str] | None = None
    angles, caps, excesses = {}, {}, {}
    for side in SIDES:
        for name in NAMES.values():
            q = lat.joints[f"{side}_{name}"]
            lim, caps[side, name] = _limits(robot, frontal, side, name)
            angles[side, name] = q
            out = (q < lim[0] - 1e-6) | (q > lim[1] + 1e-6)
            excess = float(np.maximum(lim[0] - q, q - lim[1]).max())
            excesses[f"{side}_{name}"] = round(max(excess, 0.0), 6)
            # "report" keeps no range of the 3-D legs (the sagittal knee and ankle are)
            if out.any() and enforce and (worst_range is None or excess > worst_range[0]):
                worst_range = (excess, range_reason(side, name, q, lim, out, t) + " (3-D legs)")
    peaks, cap = limit_peaks(angles, lat.torques, caps, t, T, counted=inner)
    for key, entry in peaks.items():
        peaks[key] = {"range_excess": excesses[key], **entry}
    worst_cap = None if cap is None or not enforce else (cap[0], cap[1] + " (3-D legs)")
    diag["joint_peaks_3d"] = peaks
    # "report" (the chain as it is, research) measures the knee in 3-D; a leg that cannot
    # reach its ankle is refused in both modes: its 3-D motion, and so its lateral ZMP,
    # would be the straight leg's, not the plan's (metres of lateral ZMP error)
    if lat.overreach > 1e-6:
        raise infeasible(
            f"a leg cannot reach its ankle in 3-D: the lateral sway tilts its plane, and it "
            f"lacks {1000 * lat.overreach:.1f} mm",
            **diag,
        )
    if knees.min() < robot.knee_min - 1e-6 and enforce:
        k = int(np.argmin(knees))
        raise infeasible(
            f"a knee would stretch beyond q_min in 3-D ({math.degrees(float(knees[k])):.1f} deg "
            f"at t = {t[k]:.3f} s): the swayed leg is longer in its tilted plane",
            **diag,
        )
    for worst in (worst_range, worst_cap):
        if worst is not None:
            raise infeasible(worst[1], **diag)
    if gap.min() <= 0.0 and enforce:
        k = int(np.argmin(gap))
        raise infeasible(f"the legs would cross in the frontal plane at t = {t[k]:.3f} s", **diag)
    _still(robot, m, lat, diag)
    if margin.min() < 0.0:
        k = int(np.argmin(margin))
        raise infeasible(
            f"the ZMP would leave the support polygon by {-margin[k]:.3f} m at t = {t[k]:.3f} s "
            f"(x {zmp_x[k]:.3f} m, y {lat.zmp[k]:.3f} m)",
            zmp_exit_t=round(float(t[k]), 6),
            **diag,
        )
    return diag


def _still(robot: RobotModel, m: Motion, lat: Lateral, diag: dict[str, Any]) -> None:
    """Support feet still in y (the sagittal checks hold them in x); soles apart in plan
    view: their rectangles never overlap in x and y at once."""
    frontal = _frontal(robot)
    for side in SIDES:
        f = m.foot(side)  # type: ignore[arg-type]
        on = np.asarray(f.support, bool)
        dy = np.abs(lat.ankles[side][:, 1] - lat.foot_y[side])[on]
        if dy.size and dy.max() > 1e-6:
            raise infeasible(
                f"the {side} support foot would slide {1000 * dy.max():.2f} mm sideways", **diag
            )
    # each sole's lateral extent where its ankle is (the swing ankles move inward)
    yl, yr = lat.ankles["left"][:, 1], lat.ankles["right"][:, 1]
    l0, l1 = yl - frontal.inner, yl + frontal.outer
    r0, r1 = yr - frontal.outer, yr + frontal.inner
    heel, toe = robot.foot.heel, robot.foot.toe
    xl, xr = m.left.x, m.right.x
    across = np.minimum(l1, r1) > np.maximum(l0, r0)  # the soles' lateral extents overlap
    along = np.minimum(xl, xr) + toe > np.maximum(xl, xr) - heel
    if (across & along).any():
        k = int(np.flatnonzero(across & along)[0])
        raise infeasible(f"the soles would overlap in plan view at t = {m.t[k]:.3f} s", **diag)
