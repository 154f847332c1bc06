"""Checks on the final motion: what every returned plan satisfies at every sample.

Every leg outline (thigh, shank, foot; both legs) outside the safety boundary, knees at
least q_min, no sole under the floor, the multibody ZMP inside the support region, and —
the robot's limits — every joint within its range, its speed limit and its torque limit
(joint speeds by central differences of the joint angles, torques by the inverse
dynamics of :mod:`planner.dynamics`). With ``limits="report"`` only the knee and ankle
ranges are kept and the rest is measured. :func:`verify` measures the diagnostics and
refuses the plan (an ``obstacle-infeasible`` problem) at the first violated property,
naming the joint, the limit, the time and by how much (for a limit: the worst excess).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planner.collision import leg_segments_xz, min_segments_box_distance, segments_xz_hit_box
from planner.dynamics import joint_torques
from planner.errors import infeasible
from planner.kinematics import LegJoints, Pose, joints_from_angles
from planner.limits import sole_height
from planner.motion import Motion
from planner.multibody import MultibodyMotion
from planner.problem import Boundary, Problem
from planner.robot import RobotModel

# Joint ranges a plan keeps even when the limits are only reported (Problem.limits).
ENFORCED_JOINTS = ("knee", "ankle")
JOINTS = ("hip", "knee", "ankle")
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
    enforce = problem.limits == "enforce"
    # limits="report" keeps the knee and ankle ranges, and the hip's where the request
    # holds the chain to it (the legacy enforce_hip_range).
    hip = ("hip",) if problem.enforce_hip_range else ()
    enforced = JOINTS if enforce else ENFORCED_JOINTS + hip
    over = {"hip": 0.0, "knee": 0.0, "ankle": 0.0}
    diag["joint_limit_excess"] = over  # rad, largest excursion past each joint's range
    worst: tuple[float, str] | None = None  # the enforced range left farthest, and why
    joints = {side: joints_from_angles(m.trunk, getattr(pose, side)) for side in SIDES}
    for side, j in joints.items():
        for name in JOINTS:
            v = np.asarray(getattr(j, name))
            lim = getattr(jl, name)
            out = (v < lim[0] - 1e-6) | (v > lim[1] + 1e-6)
            excess = float(np.maximum(lim[0] - v, v - lim[1]).max())
            over[name] = max(over[name], round(max(excess, 0.0), 6))
            if out.any() and name in enforced and (worst is None or excess > worst[0]):
                worst = (excess, _range_reason(side, name, v, lim, out, m.t))
    if worst is not None:
        raise infeasible(worst[1], **diag)
    tau = joint_torques(
        robot, pose, m.left.x, m.right.x, m.left.support, m.right.support, problem.sample_time
    )
    peaks, refusal = joint_peaks(robot, joints, tau, m.t, problem.sample_time)
    # per joint kind over both legs, from the per-joint peaks (speeds computed once)
    diag["max_joint_speed"] = {n: max(peaks[f"{s}_{n}"]["speed"] for s in SIDES) for n in JOINTS}
    diag["max_joint_acceleration"] = _joint_accelerations(joints, problem)
    diag["max_joint_torque"] = {n: max(peaks[f"{s}_{n}"]["torque"] for s in SIDES) for n in JOINTS}
    diag["joint_peaks"] = peaks
    diag["limits"] = limits_summary(robot, problem.limits)
    diag["swing_sole_apex"] = swing_sole_apex(robot, m, b)
    diag["swing_overshoot"] = swing_overshoot(m, b)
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
    if refusal is not None and enforce:
        raise infeasible(refusal, **diag)
    return diag


def joint_peaks(
    robot: RobotModel,
    joints: dict[str, LegJoints],
    tau: dict[str, np.ndarray],
    t: np.ndarray,
    T: float,
) -> tuple[dict[str, dict[str, Any]], str | None]:
    """Per joint: peak speed (rad/s) and torque (N m), when, the limits and the ratios;
    and the refusal for the limit exceeded most (relative to the limit), if any."""
    peaks: dict[str, dict[str, Any]] = {}
    worst: tuple[float, str] | None = None
    for side, j in joints.items():
        for name in JOINTS:
            key = f"{side}_{name}"
            speed = np.abs(np.gradient(np.asarray(getattr(j, name), dtype=float), T))
            torque = np.abs(np.asarray(tau[key], dtype=float))
            entry: dict[str, Any] = {}
            for what, v, caps, unit in (
                ("speed", speed, robot.speed_limits, "rad/s"),
                ("torque", torque, robot.torque_limits, "N m"),
            ):
                k = int(np.argmax(v))
                limit = None if caps is None else float(getattr(caps, name))
                ratio = None if limit is None else float(v[k]) / limit
                entry[what] = round(float(v[k]), 4)
                entry[f"{what}_at"] = round(float(t[k]), 4)
                entry[f"{what}_limit"] = limit
                entry[f"{what}_ratio"] = None if ratio is None else round(ratio, 4)
                if ratio is not None and ratio > 1.0 + 1e-9 and (worst is None or ratio > worst[0]):
                    out = np.flatnonzero(v > limit)  # type: ignore[operator]
                    worst = (
                        ratio,
                        f"the {side} {name} would exceed its {what} limit of {limit:g} {unit} "
                        f"from t = {t[out[0]]:.3f} s, reaching {v[k]:.2f} {unit} "
                        f"({ratio:.2f}x the limit) at t = {t[k]:.3f} s",
                    )
            peaks[key] = entry
    return peaks, None if worst is None else worst[1]


def limits_summary(robot: RobotModel, mode: str) -> dict[str, Any]:
    """Which of the robot's limits the plan keeps (``enforced``) and which it could not
    check because the robot model gives none."""
    given = ["range"]
    missing: list[str] = []
    for what, caps in (("speed", robot.speed_limits), ("torque", robot.torque_limits)):
        (given if caps is not None else missing).append(what)
    out: dict[str, Any] = {
        "mode": mode,
        "enforced": given if mode == "enforce" else ["range (knee and ankle)"],
        "not_given": missing,
    }
    if missing:
        out["note"] = (
            f"the robot model gives no joint {' or '.join(missing)} limits: they are "
            "reported, not checked"
        )
    return out


def swing_sole_apex(robot: RobotModel, m: Motion, b: Boundary) -> dict[str, float]:
    """Per leg, the highest point its sole reaches above the safety boundary's top (m)
    while it swings over the obstacle (a good motion lifts the feet no higher than it
    needs)."""
    out = {}
    for side in SIDES:
        f = m.foot(side)  # type: ignore[arg-type]
        over = (~f.support) & (f.x + robot.foot.toe > b.x0) & (f.x - robot.foot.heel < b.x1)
        if not over.any():
            continue
        low = sole_height(robot, f.x[over], f.z[over], f.pitch[over])
        out[side] = round(float(low.max()) - b.top, 6)
    return out


def swing_overshoot(m: Motion, b: Boundary) -> dict[str, dict[str, float]]:
    """Per leg, how far its ankle goes behind its lift-off and ahead of its landing (m)
    during the swing that crosses the obstacle: room the motion needs along the path
    besides the obstacle's (a foot swung 0.5 m past its landing and back is within every
    limit, but it sweeps what stands there)."""
    out = {}
    for side in SIDES:
        f = m.foot(side)  # type: ignore[arg-type]
        edges = np.flatnonzero(np.diff(np.concatenate([[0], (~f.support).astype(int), [0]])))
        for a, e in zip(edges[::2], edges[1::2], strict=True):
            x = f.x[max(a - 1, 0) : e + 1]  # from the last stance sample to the first
            if x[0] < b.x0 and x[-1] > b.x1:
                out[side] = {
                    "behind": round(max(0.0, float(x[0] - x.min())), 6),
                    "ahead": round(max(0.0, float(x.max() - x[-1])), 6),
                }
    return out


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
        reason += f" (the leg needs more hip {need} than the robot has)"
    excess = float(max(lim[0] - v[k], v[k] - lim[1]))
    reason += f": {math.degrees(excess):.1f} deg past the limit"
    return reason


def _joint_accelerations(joints: dict[str, LegJoints], problem: Problem) -> dict[str, float]:
    """Largest joint acceleration (rad/s², second differences) per joint kind, over both
    legs."""
    T = problem.sample_time
    acc = {"hip": 0.0, "knee": 0.0, "ankle": 0.0}
    for j in joints.values():
        for name in acc:
            v = np.asarray(getattr(j, name), dtype=float)
            a = np.abs(v[2:] - 2.0 * v[1:-1] + v[:-2]).max() / (T * T)
            acc[name] = max(acc[name], round(float(a), 3))
    return acc
