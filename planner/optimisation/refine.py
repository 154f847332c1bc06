"""The refinement a caller may ask for: the second stage's problem run on a returned plan.

``refine.enabled`` in the request: the plan the planner returns (the chain's, or the
second stage's) is the start of one more run of :func:`planner.optimisation.solve.
make_executable` — the same NLP, the same built solvers, the same rows (ZMP inside the
support region, every joint's range, speed and torque, reach, clearance, floor) — with
the settled solvers (their cost weighs more, and each solve runs until the cost settles:
joint speeds and ankle heights, a small pull to the start) and no early stop once the rows
are met. The result passes the checks every plan passes (:func:`planner.checks.verify.
verify`), or the plan is returned as it was, with the reason in ``refinement``.

Budget: ``max_wall_time`` (s) bounds the solves (the deadline of make_executable); a
solver built on first use is not counted (``build_time``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.chain.footholds import Gait
from planner.chain.motion import Motion, legs
from planner.checks.frontal import Lateral
from planner.checks.verify import verify
from planner.errors import Problem as ProblemError
from planner.problem import Problem
from planner.robot.kinematics import KinematicsError, Pose
from planner.robot.multibody import MultibodyMotion, multibody

# make_executable's outcome -> the document's refinement.status
STATUS = {"max_iter": "failed", "stalled": "failed", "out_of_time": "max_time"}


@dataclass(frozen=True)
class Refined:
    """The refinement's result: the refined motion (None: the plan stays as it was)."""

    info: dict[str, Any]  # the document's ``refinement`` block
    elapsed_ms: float  # wall time of the refinement, ms
    motion: Motion | None = None
    pose: Pose | None = None
    mb: MultibodyMotion | None = None
    diagnostics: dict[str, Any] = field(default_factory=dict)  # the refined motion's checks
    lateral: Lateral | None = None  # its 3-D motion (planner.checks.frontal)


def refine(
    problem: Problem,
    gait: Gait,
    motion: Motion,
    mb1: MultibodyMotion,
    zref: np.ndarray,
    max_wall_time: float,
) -> Refined:
    """The second stage's problem from ``motion`` (a plan's final motion; ``mb1`` its
    first loop's multibody ZMP, ``zref`` its ZMP reference), within ``max_wall_time`` s."""
    from planner.optimisation.solve import make_executable  # CasADi only when asked for

    t0 = time.perf_counter()
    out = make_executable(problem, gait, motion, None, t0 + max_wall_time, settle=True)
    info: dict[str, Any] = {
        "status": STATUS.get(out.status, out.status),
        "iterations": out.iterations,
        "solve_time": round(out.solve_time, 4),
        "build_time": round(out.build_time, 4),
        "rounds": out.rounds,
    }
    why = f"the optimisation ended {out.status} after {out.iterations} iterations"
    if info["status"] == "solved" and out.motion is not None:
        robot = problem.robot
        try:
            pose = legs(robot, out.motion)
            mb = multibody(robot, pose, problem.sample_time)
            diag, lat = verify(problem, gait, out.motion, pose, mb1, mb, zref)
        except KinematicsError as exc:
            why = f"a leg cannot follow the refined motion: {exc}"
        except ProblemError as exc:
            if exc.slug != "obstacle-infeasible":
                raise
            why = f"the refined motion breaks a check: {exc.detail}"
        else:
            info["returned"] = "refined plan"
            return Refined(info, _ms(t0), out.motion, pose, mb, diag, lat)
        info["status"] = "failed"
    info.update(returned="the plan as it was", reason=why)
    return Refined(info, _ms(t0))


def _ms(t0: float) -> float:
    return round((time.perf_counter() - t0) * 1000, 3)
