"""Checks on the final motion: what every returned plan satisfies at every sample.

Every leg outline (thigh, shank, foot; both legs) outside the safety boundary, knees at
least q_min, the joints within the robot's ranges (knee and ankle always, the hip when
the request enforces it; every excess is reported in ``diagnostics.joint_limit_excess``),
no sole under the floor, and the multibody ZMP inside the support region. :func:`verify`
measures the diagnostics and refuses the plan (an ``obstacle-infeasible`` problem) at the
first violated property (for the joint ranges: the one left farthest).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planner.collision import leg_segments_xz, min_segments_box_distance, segments_xz_hit_box
from planner.errors import infeasible
from planner.kinematics import LegJoints, Pose, joints_from_angles
from planner.limits import sole_height
from planner.motion import Motion
from planner.multibody import MultibodyMotion
from planner.problem import Boundary, Problem
from planner.robot import RobotModel

# Joint ranges every plan must keep; the hip's only when the request asks
# (Problem.enforce_hip_range): the trailing leg can need more extension than HRP-2's 42 deg.
ENFORCED_JOINTS = ("knee", "ankle")
# m, how far a sole may dip under the floor: ten times the plan document's resolution
# (1 um), as the tests read it. Next to a rest end a swing foot's edge can dip a few um
# when the foot angle polynomial has begun to turn before the ankle has risen (seen at
# 20 ms samples).
FLOOR_TOL = 1e-5
SIDES = ("left", "right")


def support_interval(robot: RobotModel, m: Motion) -> tuple[np.ndarray, np.ndarray]:
    """Support region [lo, hi] (m) per sample: the stance sole or both soles' hull."""
    heel, toe = robot.foot.heel, robot.foot.toe
    lo = np.full(m.t.shape, np.inf)
    hi = np.full(m.t.shape, -np.inf)
    for f in (m.left, m.right):
        lo = np.where(f.support, np.minimum(lo, f.x - heel), lo)
        hi = np.where(f.support, np.maximum(hi, f.x + toe), hi)
    return lo, hi


def leg_clearances(
    robot: RobotModel, pose: Pose, b: Boundary, obstacle_box: Boundary
) -> dict[str, Any]:
    out: dict[str, Any] = {"hits": np.zeros(pose.hip_x.shape, dtype=bool)}
    dmin = np.inf
    ob = obstacle_box
    for leg in (pose.left, pose.right):
        s = leg_segments_xz(robot, pose.hip_x, pose.hip_z, leg)
        out["hits"] |= segments_xz_hit_box(s, b)
        # The closest segment, in any order (the minimum is exact).
        p = np.stack((s[0].ravel(), s[1].ravel()), axis=-1)
        q = np.stack((s[2].ravel(), s[3].ravel()), axis=-1)
        dmin = min(dmin, min_segments_box_distance(p, q, ob.x0, ob.x1, ob.top))
    out["min_clearance"] = dmin
    return out


def verify(
    problem: Problem,
    m: Motion,
    pose: Pose,
    mb1: MultibodyMotion,
    mb2: MultibodyMotion,
    zref: np.ndarray,
) -> dict[str, Any]:
    """The plan's properties on every sample; a violated one refuses the plan."""
    robot, b, ob = problem.robot, problem.boundary, problem.obstacle
    obstacle_box = Boundary(ob.distance, ob.distance + ob.width, ob.height)
    cl = leg_clearances(robot, pose, b, obstacle_box)
    knees = np.minimum(pose.left.thigh - pose.left.shank, pose.right.thigh - pose.right.shank)
    lo, hi = support_interval(robot, m)
    margin = np.minimum(mb2.zmp - lo, hi - mb2.zmp)
    diag = {
        "min_clearance": round(cl["min_clearance"], 6),
        "min_zmp_margin": round(float(margin.min()), 6),
        "max_zmp_error_first_loop": round(float(np.abs(mb1.zmp - zref).max()), 6),
        "max_zmp_error": round(float(np.abs(mb2.zmp - zref).max()), 6),
        "min_knee_angle": round(float(knees.min()), 6),
    }
    if cl["hits"].any():
        k = int(np.flatnonzero(cl["hits"])[0])
        raise infeasible(
            f"the legs could not be kept out of the safety boundary (first contact at "
            f"t = {m.t[k]:.3f} s): the obstacle is too large for a collision-free swing",
            **diag,
        )
    jl = robot.joint_limits
    enforced = ENFORCED_JOINTS + (("hip",) if problem.enforce_hip_range else ())
    over = {"hip": 0.0, "knee": 0.0, "ankle": 0.0}
    diag["joint_limit_excess"] = over  # rad, largest excursion past each joint's range
    worst: tuple[float, str] | None = None  # the enforced range left farthest, and why
    joints = {side: joints_from_angles(m.trunk, getattr(pose, side)) for side in SIDES}
    for side, j in joints.items():
        for name in ("hip", "knee", "ankle"):
            v = np.asarray(getattr(j, name))
            lim = getattr(jl, name)
            out = (v < lim[0] - 1e-6) | (v > lim[1] + 1e-6)
            excess = float(np.maximum(lim[0] - v, v - lim[1]).max())
            over[name] = max(over[name], round(max(excess, 0.0), 6))
            if out.any() and name in enforced and (worst is None or excess > worst[0]):
                worst = (excess, _range_reason(side, name, v, lim, out, m.t))
    if worst is not None:
        raise infeasible(worst[1], **diag)
    diag["max_joint_speed"], diag["max_joint_acceleration"] = _joint_rates(joints, problem)
    for side in SIDES:
        f = m.foot(side)  # type: ignore[arg-type]
        low = sole_height(robot, f.x, f.z, f.pitch)
        if low.min() < -FLOOR_TOL:
            k = int(np.argmin(low))
            raise infeasible(
                f"the {side} foot would go {-low[k] * 1000:.1f} mm under the floor at "
                f"t = {m.t[k]:.3f} s",
                **diag,
            )
    if knees.min() < robot.knee_min - 1e-6:
        k = int(np.argmin(knees))
        raise infeasible(
            f"a knee would stretch beyond q_min ({math.degrees(float(knees[k])):.1f} deg at "
            f"t = {m.t[k]:.3f} s)",
            **diag,
        )
    if margin.min() < 0:
        k = int(np.argmin(margin))
        raise infeasible(
            f"the ZMP would leave the support region by {-margin[k]:.3f} m at t = {m.t[k]:.3f} s",
            **diag,
        )
    return diag


def _range_reason(
    side: str,
    name: str,
    v: np.ndarray,
    lim: tuple[float, float],
    out: np.ndarray,
    t: np.ndarray,
) -> str:
    """Why a joint's range refuses the plan: where it leaves the range and how far it goes."""
    k0 = int(np.flatnonzero(out)[0])
    k = int(np.argmax(np.maximum(lim[0] - v, v - lim[1])))
    reason = (
        f"the {side} {name} would leave its range [{math.degrees(lim[0]):.0f}, "
        f"{math.degrees(lim[1]):.0f}] deg from t = {t[k0]:.3f} s, reaching "
        f"{math.degrees(float(v[k])):.1f} deg at t = {t[k]:.3f} s"
    )
    if name == "hip":
        need = "flexion" if v[k] < lim[0] else "extension"
        reason += (
            f" (the leg needs more hip {need} than the robot has; without "
            "enforce_hip_range a plan may come back, with the excess reported in "
            "diagnostics.joint_limit_excess)"
        )
    return reason


def _joint_rates(
    joints: dict[str, LegJoints], problem: Problem
) -> tuple[dict[str, float], dict[str, float]]:
    """Largest joint speed (rad/s, central differences) and acceleration (rad/s², second
    differences) per joint, over both legs: the plan does not limit them (the robot model
    has no speed or torque limits), an integrator compares them with the robot's."""
    T = problem.sample_time
    speed = {"hip": 0.0, "knee": 0.0, "ankle": 0.0}
    acc = dict(speed)
    for j in joints.values():
        for name in speed:
            v = np.asarray(getattr(j, name), dtype=float)
            speed[name] = max(speed[name], round(float(np.abs(np.gradient(v, T)).max()), 4))
            a = np.abs(v[2:] - 2.0 * v[1:-1] + v[:-2]).max() / (T * T)
            acc[name] = max(acc[name], round(float(a), 3))
    return speed, acc
