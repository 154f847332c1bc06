"""The plan a request gets: the chain's and the second stage's result, and its document.

:class:`Plan` holds every stage's output the document is made of; :func:`plan_document`
turns it into the contract's plan document (numpy arrays; ``planner.dumps`` encodes it),
:class:`FeasibilityReport` the feasibility answer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.answer.schemas import PlanRequest, filled_request
from planner.chain.feasibility import Feasibility
from planner.chain.footholds import Gait, Step
from planner.chain.motion import FootTrack, Motion
from planner.checks.frontal import Lateral
from planner.problem import Problem
from planner.robot.dynamics import joint_torques
from planner.robot.kinematics import LegAngles, Pose, joints_from_angles, leg_fk
from planner.robot.model import robot_to_dict
from planner.robot.multibody import MultibodyMotion, second_derivative


# The plan -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Plan:
    problem: Problem
    request: PlanRequest
    feasibility: Feasibility
    gait: Gait
    t: np.ndarray
    zmp_ref: np.ndarray
    first: Motion
    final: Motion
    pose: Pose
    mb_first: MultibodyMotion
    mb_final: MultibodyMotion
    diagnostics: dict[str, Any]
    refinement: dict[str, Any] = field(default_factory=lambda: {"status": "not_requested"})
    second: dict[str, Any] = field(default_factory=lambda: {"status": "not_needed"})
    lateral: Lateral | None = None  # the 3-D motion; None: a sagittal-only plan

    def document(self) -> dict[str, Any]:
        return plan_document(self)


# a leg's joints in the document, the robot's chain order (contract, "The frontal plane")
JOINT_NAMES = ("hip_yaw", "hip_roll", "hip", "knee", "ankle", "ankle_roll")

# Digits of the published samples. Positions and angles to 1e-9 (m, rad): a consumer that
# recomputes the ZMP from them by second differences over T = 5 ms amplifies rounding by
# 4/T² (1e-6 gave up to ±3 mm of ZMP noise; 1e-9 gives a few µm). Everything else to 1e-6.
POSITION_DECIMALS = 9
DECIMALS = 6


def _r(a: np.ndarray, nd: int = DECIMALS) -> np.ndarray:
    return np.round(np.asarray(a, dtype=float), nd)


def _p(a: np.ndarray) -> np.ndarray:
    return _r(a, POSITION_DECIMALS)


def joint_rates(q: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity (central differences, one-sided at the ends, as diagnostics.max_joint_speed)
    and acceleration (the second differences the multibody ZMP is computed with) of a
    sampled joint angle."""
    return np.gradient(q, T), second_derivative(q, T)


def plan_document(p: Plan) -> dict[str, Any]:
    """The contract's plan document (numpy arrays; encode with ``planner.dumps``)."""
    robot = p.problem.robot
    m, pose = p.final, p.pose
    traj: dict[str, Any] = {
        "t": _r(p.t),
        "zmp_ref": _r(p.zmp_ref),
        "zmp_first_loop": _r(p.mb_first.zmp),
        "zmp": _r(p.mb_final.zmp),
        "cog": {"x": _r(p.mb_final.cog_x), "z": _r(p.mb_final.cog_z)},
        "hip": {"x": _p(m.hip_x), "z": _p(m.hip_z)},
        "trunk_pitch": _p(m.trunk),
        "joints": {},
        "joint_velocities": {},
        "joint_accelerations": {},
        "joint_torques": {},
    }
    T = p.problem.sample_time
    tau = joint_torques(robot, pose, m.left.x, m.right.x, m.left.support, m.right.support, T)
    lat = p.lateral
    for side in ("left", "right"):
        leg: LegAngles = getattr(pose, side)
        f: FootTrack = m.foot(side)  # type: ignore[arg-type]
        traj[side] = {"foot_pitch": _p(f.pitch), "support": f.support.copy()}
        if lat is None:
            knee, ankle = leg_fk(robot, m.hip_x, m.hip_z, leg)
            traj[side]["knee"] = {"x": _p(knee[0]), "z": _p(knee[1])}
            traj[side]["ankle"] = {"x": _p(ankle[0]), "z": _p(ankle[1])}
            j = joints_from_angles(m.trunk, leg)
            angles = {n: np.asarray(getattr(j, n), dtype=float) for n in ("hip", "knee", "ankle")}
            torques = {n: tau[f"{side}_{n}"] for n in angles}
        else:
            # the 3-D legs: true positions, the robot's own six joints (contract, "The
            # frontal plane"), the 3-D inverse dynamics' torques
            for what, pts in (("knee", lat.knees[side]), ("ankle", lat.ankles[side])):
                traj[side][what] = {"x": _p(pts[:, 0]), "y": _p(pts[:, 1]), "z": _p(pts[:, 2])}
            angles = {n: lat.joints[f"{side}_{n}"] for n in JOINT_NAMES}
            torques = {n: lat.torques[f"{side}_{n}"] for n in JOINT_NAMES}
        for name, q in angles.items():
            vel, acc = joint_rates(q, T)
            traj["joints"][f"{side}_{name}"] = _p(q)
            traj["joint_velocities"][f"{side}_{name}"] = _r(vel)
            traj["joint_accelerations"][f"{side}_{name}"] = _r(acc)
            traj["joint_torques"][f"{side}_{name}"] = _r(torques[name])
    if lat is not None:
        traj["zmp_ref_y"] = _r(lat.zmp_ref)
        traj["zmp_first_loop_y"] = _r(lat.zmp_first)
        traj["zmp_y"] = _r(lat.zmp)
        traj["cog"]["y"] = _r(lat.cog)
        traj["hip"]["y"] = _p(lat.hip)
        # the keys in the contract's order: x, y, z
        traj["cog"] = {k: traj["cog"][k] for k in ("x", "y", "z")}
        traj["hip"] = {k: traj["hip"][k] for k in ("x", "y", "z")}
    fz = p.feasibility
    return {
        "feasible": True,
        "robot": robot_to_dict(robot),
        "request": filled_request(p.request),
        "step_over": {
            "first_leg": p.problem.first_leg,
            "step_length": round(fz.step_length, 6),
            "hip_height": round(fz.hip_height, 6),
            "rear_ankle_x": round(fz.rear_ankle_x, 6),
            "front_ankle_x": round(fz.front_ankle_x, 6),
            "hip_x_double_support": round(fz.hip_x, 6),
            "delta_ds": round(fz.delta_ds, 6),
            "standard_hip_height": fz.standard_height,
            # the straddle's own sizing (a short straddle's is not the request's)
            "hip_tolerance": p.problem.gait.hip_tolerance,
            "knee_min": round(p.problem.gait.straddle_knee_min, 6),
            # the crossing steps' timing (the planner's, where it chose a faster one)
            "over_single": p.problem.gait.times.over_single,
        },
        "plane": "sagittal" if p.lateral is None else "3d",
        "footholds": [_foothold(s, p.lateral) for s in p.gait.steps],
        "trajectory": traj,
        "diagnostics": p.diagnostics,
        "second_stage": p.second,
        "refinement": p.refinement,
    }


def _foothold(s: Step, lat: Lateral | None) -> dict[str, Any]:
    y = {} if lat is None else {"y": round(lat.foot_y[s.foot], 6)}
    return {
        "foot": s.foot,
        "x": round(s.x_to, 6),
        **y,
        "from_x": round(s.x_from, 6),
        "lift_off": round(s.t_lift, 6),
        "touch_down": round(s.t_land, 6),
        "kind": s.kind,
    }


@dataclass(frozen=True)
class FeasibilityReport:
    feasibility: Feasibility
    timings_ms: dict[str, float]

    def document(self) -> dict[str, Any]:
        f = self.feasibility
        checked = "straddle (§IV.A) and the whole crossing chain (§IV.B-D)"
        if not f.feasible:
            return {
                "feasible": False,
                "reason": f.reason,
                "checked": checked,
                "timings_ms": self.timings_ms,
            }
        return {
            "feasible": True,
            "reason": None,
            "checked": checked,
            "step_length": round(f.step_length, 6),
            "hip_height": round(f.hip_height, 6),
            "rear_ankle_x": round(f.rear_ankle_x, 6),
            "front_ankle_x": round(f.front_ankle_x, 6),
            "hip_x_double_support": round(f.hip_x, 6),
            "delta_ds": round(f.delta_ds, 6),
            "knee_rear": round(f.knee_rear, 6),
            "knee_front": round(f.knee_front, 6),
            "boundary_clearance": round(f.clearance, 6),
            "hip_height_raised": f.hip_height_raised,
            "standard_hip_height": f.standard_height,
            "timings_ms": self.timings_ms,
        }
