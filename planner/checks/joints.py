"""The robot's limits on every sample: joint ranges, speeds and torques.

Joint speeds by central differences of the joint angles, torques by the inverse dynamics
of :mod:`planner.robot.dynamics`; with ``limits="report"`` only the knee and ankle ranges
are kept and the rest is measured.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planner.problem import Problem
from planner.robot.kinematics import LegJoints
from planner.robot.model import RobotModel

# Joint ranges a plan keeps even when the limits are only reported (Problem.limits).
ENFORCED_JOINTS = ("knee", "ankle")


JOINTS = ("hip", "knee", "ankle")


Caps = tuple[float | None, float | None]  # a joint's (speed rad/s, torque N m) limits


def joint_peaks(
    robot: RobotModel,
    joints: dict[str, LegJoints],
    tau: dict[str, np.ndarray],
    t: np.ndarray,
    T: float,
) -> tuple[dict[str, dict[str, Any]], str | None]:
    """Per pitch joint: peak speed (rad/s) and torque (N m), when, the limits and the
    ratios; and the refusal for the limit exceeded most (relative to the limit), if any."""
    sp, tq = robot.speed_limits, robot.torque_limits
    angles, caps = {}, {}
    for side, j in joints.items():
        for name in JOINTS:
            angles[side, name] = np.asarray(getattr(j, name), dtype=float)
            caps[side, name] = (
                None if sp is None else float(getattr(sp, name)),
                None if tq is None else float(getattr(tq, name)),
            )
    peaks, worst = limit_peaks(angles, tau, caps, t, T)
    return peaks, None if worst is None else worst[1]


def limit_peaks(
    angles: dict[tuple[str, str], np.ndarray],
    tau: dict[str, np.ndarray],
    caps: dict[tuple[str, str], Caps],
    t: np.ndarray,
    T: float,
    counted: np.ndarray | None = None,
) -> tuple[dict[str, dict[str, Any]], tuple[float, str] | None]:
    """Per joint (``angles`` keyed by (side, name); ``tau`` by "side_name"): peak speed
    (central differences) and |torque|, when, the limits and the ratios; and (ratio, the
    refusal) for the limit exceeded most. ``counted``: the samples whose torques count (all
    where None)."""
    peaks: dict[str, dict[str, Any]] = {}
    worst: tuple[float, str] | None = None
    for (side, name), q in angles.items():
        key = f"{side}_{name}"
        speed = np.abs(np.gradient(q, T))
        torque = np.abs(np.asarray(tau[key], dtype=float))
        if counted is not None:
            torque = np.where(counted, torque, 0.0)
        entry: dict[str, Any] = {}
        for (what, unit), v, limit in zip(
            (("speed", "rad/s"), ("torque", "N m")), (speed, torque), caps[side, name], strict=True
        ):
            k = int(np.argmax(v))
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
    return peaks, worst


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


def range_reason(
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


def joint_accelerations(joints: dict[str, LegJoints], problem: Problem) -> dict[str, float]:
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
