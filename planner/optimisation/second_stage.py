"""The second stage on one start: the optimisation, then the checks every plan passes.

The chain's plan broke a check (a limit, most often): :func:`planner.optimisation.solve.
make_executable` reshapes it; its result passes the same checks (:mod:`planner.checks`)
or the plan is refused with what stopped it: what the chain's plan broke and the rows the
optimisation could not meet.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from planner.chain.footholds import Gait
from planner.chain.motion import Motion, legs
from planner.checks.frontal import Lateral
from planner.checks.verify import verify
from planner.errors import Problem as ProblemError
from planner.errors import infeasible
from planner.problem import Problem
from planner.robot.kinematics import KinematicsError, Pose
from planner.robot.multibody import MultibodyMotion, multibody

if TYPE_CHECKING:
    from planner.optimisation.grid import ExecOptions
    from planner.optimisation.solve import Solution

# Units of the second stage's row violations (planner.optimisation.nlp.Formulation.violations).
VIOLATION_UNITS = {
    "zmp": "m",
    "joint range": "rad",
    "joint speed": "of the limit",
    "joint torque": "of the limit",
    "reach": "m² of hip-ankle distance²",
    "clearance": "m",
    "floor": "m",
}


# The second stage's and the refinement's wall-clock figures (s): in a plan, also in
# diagnostics.timings_ms (ms), which ?timings=false leaves out with them; never in a refusal.
WALL_CLOCK = ("solve_time", "build_time")


def wall_clock_ms(block: dict[str, Any], prefix: str) -> dict[str, float]:
    """A block's wall-clock figures as timings: ``{prefix}_solve`` and ``{prefix}_build``, ms."""
    return {
        f"{prefix}_{key.removesuffix('_time')}": round(block[key] * 1000, 3)
        for key in WALL_CLOCK
        if block.get(key) is not None
    }


def second_stage(
    problem: Problem,
    gait: Gait,
    motion: Motion,
    mb1: MultibodyMotion,
    zref: np.ndarray,
    chain_refusal: ProblemError,
    deadline: float | None = None,
    iterations: int | None = None,
    start: str = "chain",
    grace: int = 0,
    met_stop: int | None = None,
    warm: Solution | None = None,
    opts: ExecOptions | None = None,
) -> tuple[
    Motion, Pose, MultibodyMotion, dict[str, Any], dict[str, Any], Lateral | None, Solution | None
]:
    """The chain's plan broke a check (a limit, most often): the optimisation of
    :mod:`planner.optimisation` reshapes it; its result passes the same checks or the plan
    is refused with what stopped it; with the last solve's decision vector and multipliers
    (an atlas node's, planner.sweep). ``met_stop``, ``warm``: see make_executable (``start``
    "atlas": ``warm`` is an atlas's, planner.pipeline.warm); ``opts``: the problem's
    margins and discretisation (default ExecOptions(): an atlas node's are tighter)."""
    from planner.optimisation.nlp import STALL_FLOOR
    from planner.optimisation.solve import ROW_TOL, make_executable

    # From the low swings, always the settled solvers (planner.optimisation.nlp.SETTLED).
    low = start == "low"
    out = make_executable(
        problem, gait, motion, opts, deadline, iterations, low, grace, met_stop, warm
    )
    info: dict[str, Any] = {
        "status": out.status,
        "iterations": out.iterations,
        "solve_time": out.solve_time,
        "build_time": out.build_time,
        "rounds": out.rounds,
        "kinematic_first": out.kinematic_first,
        "chain_refusal": chain_refusal.detail,
        "warm_start": start,
    }
    why = chain_refusal.detail
    exit_t = None  # where the last motion's ZMP left the support region, if that stopped it
    # The last solve's motion first; else the last round that met all its rows at the
    # nodes (a solve that then diverged or ran out of time leaves a last iterate whose
    # refusal says little: "the ZMP would leave the support region by 597 m").
    for i, m in enumerate(x for x in (out.motion, out.fallback) if x is not None):
        try:
            pose = legs(problem.robot, m)
            mb = multibody(problem.robot, pose, problem.sample_time)
            diag, lat = verify(problem, gait, m, pose, mb1, mb, zref)
            sol = out.solution if i == 0 else None  # (a fallback's is not the last solve's)
            return m, pose, mb, diag, {**info, "fallback": i > 0}, lat, sol
        except KinematicsError as exc:
            why, exit_t = f"a leg cannot follow the optimised motion: {exc}", None
        except ProblemError as exc:
            if exc.slug != "obstacle-infeasible":
                raise
            why, exit_t = exc.detail, exc.extra.get("zmp_exit_t")
    # The refusal's fields: the chain's (its reason is the detail's) and this stage's.
    extra = {k: v for k, v in chain_refusal.extra.items() if k != "reason"}
    # No wall-clock figure in a refusal: the same request gives the same problem document.
    extra["second_stage"] = {k: v for k, v in info.items() if k not in WALL_CLOCK}
    rows = {k: v for k, v in out.violations.items() if k != "lift" and v > ROW_TOL}
    kind = max(rows, key=lambda k: rows[k], default=None)
    only_kinematic = out.kinematic_first and out.rounds == 1
    far = kind is not None and rows[kind] > STALL_FLOOR and out.fallback is None
    if out.motion is not None and (only_kinematic or far):
        # Only the kinematic first solve ran (it did not meet its rows, or no time was
        # left for the whole problem): its iterate, whose ZMP and torques were left free,
        # is no motion to judge (0.30 x 0.10 m: "the ZMP would leave the support region by
        # 597 m"); nor is the last iterate of a solve that ended far from its rows, with no
        # round that met them (HRP-2's 0.30 x 0.10 m at over_double 0.1 s: "by 61.121 m";
        # nearer, what its motion breaks says how near it came). What stops the plan is then
        # what the chain's plan broke, and the rows the optimisation could not meet.
        if kind:
            what = f"its {kind} rows violated by up to {rows[kind]:.3g} {VIOLATION_UNITS[kind]}"
        elif out.status == "solved":
            what = "no time or iterations were left for the whole problem after it"
        else:
            what = "no motion within the joint ranges, speeds, reach, clearance and floor"
        solve = "kinematic first solve" if only_kinematic else "last solve"
        raise infeasible(
            f"{chain_refusal.detail} (the executable-motion optimisation's {solve} "
            f"ended {out.status} after {out.iterations} iterations: {what})",
            **extra,
        )
    chain = (
        f"the paper's chain found {chain_refusal.detail}"
        if chain_refusal.extra.get("stage") == "points"
        else f"the paper's chain gave a plan that breaks a check — {chain_refusal.detail} —"
    )
    raise infeasible(
        f"{why} ({chain} "
        f"and the executable-motion optimisation ended {out.status} after "
        f"{out.iterations} iterations without a motion that keeps every limit)",
        **{k: v for k, v in extra.items() if k != "zmp_exit_t"},
        **({} if exit_t is None else {"zmp_exit_t": exit_t}),
    )
