"""Every check of a plan, in order, at every sample: :func:`verify`.

Every leg outline (thigh, shank, foot; both legs) outside the safety boundary, knees at
least q_min, no sole under the floor, the multibody ZMP inside the support region, and —
the robot's limits — every joint within its range, its speed limit and its torque limit
(joint speeds by central differences of the joint angles, torques by the inverse
dynamics of :mod:`planner.robot.dynamics`). With ``limits="report"`` only the knee and ankle
ranges are kept and the rest is measured. :func:`verify` measures the diagnostics and
refuses the plan (an ``obstacle-infeasible`` problem) at the first violated property,
naming the joint, the limit, the time and by how much (for a limit: the worst excess).
Then, in 3-D (``Problem.plane``), :mod:`planner.checks.frontal`'s checks of the lateral
motion: the ZMP in the support polygon in (x, y), the yaw and roll joints, the 3-D legs.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planner.chain.footholds import Gait
from planner.chain.motion import Motion
from planner.checks.clearance import leg_clearances, swing_overshoot, swing_sole_apex
from planner.checks.frontal import Lateral, lateral_plan, verify_frontal
from planner.checks.joints import (
    ENFORCED_JOINTS,
    JOINTS,
    joint_accelerations,
    joint_peaks,
    limits_summary,
    range_reason,
)
from planner.checks.support import SIDES, support_interval
from planner.errors import infeasible
from planner.problem import Problem
from planner.robot.collision import Boundary
from planner.robot.dynamics import joint_torques
from planner.robot.kinematics import Pose, joints_from_angles
from planner.robot.limits import sole_height
from planner.robot.multibody import MultibodyMotion

# m, how far a sole may dip under the floor: ten times the plan document's resolution
# (1 um), as the tests read it. Next to a rest end a swing foot's edge can dip a few um
# when the foot angle polynomial has begun to turn before the ankle has risen (seen at
# 20 ms samples).
FLOOR_TOL = 1e-5


def verify(
    problem: Problem,
    gait: Gait,
    m: Motion,
    pose: Pose,
    mb1: MultibodyMotion,
    mb2: MultibodyMotion,
    zref: np.ndarray,
) -> tuple[dict[str, Any], Lateral | None]:
    """The plan's properties on every sample; a violated one refuses the plan. With the
    plane in 3-D (``plane``: "3d") also the 3-D motion's (:mod:`planner.checks.frontal`),
    returned with the diagnostics."""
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
                worst = (excess, range_reason(side, name, v, lim, out, m.t))
    if worst is not None:
        raise infeasible(worst[1], **diag)
    tau = joint_torques(
        robot, pose, m.left.x, m.right.x, m.left.support, m.right.support, problem.sample_time
    )
    peaks, refusal = joint_peaks(robot, joints, tau, m.t, problem.sample_time)
    # per joint kind over both legs, from the per-joint peaks (speeds computed once)
    diag["max_joint_speed"] = {n: max(peaks[f"{s}_{n}"]["speed"] for s in SIDES) for n in JOINTS}
    diag["max_joint_acceleration"] = joint_accelerations(joints, problem)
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
        # zmp_exit_t: the pipeline tells a standing phase too short from the rest by it
        raise infeasible(
            f"the ZMP would leave the support region by {-margin[k]:.3f} m at t = {m.t[k]:.3f} s",
            zmp_exit_t=round(float(m.t[k]), 6),
            **diag,
        )
    if refusal is not None and enforce:
        raise infeasible(refusal, **diag)
    if problem.plane != "3d":
        diag["plane"] = "sagittal"
        return diag, None
    # the sagittal margin keeps its figure; min_zmp_margin becomes the 2-D one
    diag["min_zmp_margin_x"] = diag["min_zmp_margin"]
    lat = lateral_plan(problem, gait, m)
    diag.update(verify_frontal(problem, m, lat, mb2.zmp, pose))
    diag["plane"] = "3d"
    return diag, lat
