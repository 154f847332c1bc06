"""The second stage warm-started from the robot's atlas (issue 28: a memory of motion).

Where the robot has an atlas (:mod:`planner.memory`) and a request's safety boundary
lies in its grid, the solved neighbours' correction and multipliers, interpolated
(:meth:`planner.memory.atlas.Atlas.hint`), start the second stage on the *atlas start*
(:func:`atlas_start`), which needs only the paper's first stages: the feasibility of the
straddle (§IV.A), the footholds and ZMP reference, the hip-height profile and the first
preview loop (§II), with the low crossing swings and the second preview loop (§III) on
their multibody ZMP. The foot planner (P1/P2, eqs. 5-9) and its re-run are not needed:
their result would only be a start, and the neighbours' solution is a better one. The
plan passes the same checks as every plan (:func:`planner.checks.verify.verify`); a warm
start that does not give one returns None, and the planner goes on as without an atlas
(the chain, then its second stages): never a refusal of its own.
"""

from __future__ import annotations

from typing import Any

from planner.answer.plan import Plan
from planner.answer.schemas import PlanRequest
from planner.chain.crossing import CrossingResult
from planner.chain.motion import Motion
from planner.errors import Problem as ProblemError
from planner.errors import infeasible
from planner.memory.atlas import Hint
from planner.optimisation.grid import ExecOptions
from planner.optimisation.second_stage import second_stage
from planner.optimisation.solve import Solution
from planner.pipeline.attempts import Attempt
from planner.pipeline.second_stages import low_start
from planner.pipeline.stages import (
    Chain,
    ChainPlan,
    Footing,
    Laps,
    assemble,
    footing,
    low_multibody,
)
from planner.problem import Problem
from planner.robot.multibody import MultibodyMotion

# Ipopt iterations a warm start may take before the planner goes on without it: its
# neighbours' solution is near this one's (on 50 obstacles between HRP-2's nodes, 0 at the
# median, at most 10 where it succeeded), and one that needs more is better left to the
# chain's starts, whose time it would take (one that failed at 25 took 2 s of 3.2).
WARM_ITERATIONS = 15
# A warm solve stops once its rows have been met for this many iterations (the start
# itself counts): the motion then keeps every limit at the nodes, and the checks decide.
WARM_MET = 1
# Said in second_stage.chain_refusal: the chain's own plan was not made.
NOT_RUN = "not run: the second stage started from the robot's atlas of solved problems"


def atlas_start(problem: Problem, fo: Footing) -> Motion:
    """The motion an atlas's corrections apply to: the first loop's hip with the low
    crossing swings and the second loop on their multibody ZMP
    (:func:`planner.pipeline.second_stages.low_start` on the first loop's hip height)."""
    return low_start(problem, fo.gains, fo.gait, fo.zref, fo.low, None)


def solve_from(
    problem: Problem,
    fo: Footing,
    start: Motion,
    mb1: MultibodyMotion,
    deadline: float | None,
    iterations: int,
    warm: Solution,
    opts: ExecOptions | None = None,
) -> tuple[Any, ...]:
    """The second stage on the atlas start from ``warm``, stopped once its rows are met
    (:func:`planner.optimisation.second_stage.second_stage`'s result; its refusal raised)."""
    return second_stage(
        problem,
        fo.gait,
        start,
        mb1,
        fo.zref,
        infeasible(NOT_RUN),
        deadline,
        iterations,
        "atlas",
        0,
        WARM_MET,
        warm,
        opts,
    )


def warm_plan(
    problem: Problem, request: PlanRequest, hint: Hint, deadline: float | None
) -> Plan | None:
    """The plan from the atlas's warm start on the straddle its corners used, or None
    (refused by the solve or a check: the planner goes on without it); the straddle's
    refusal (§IV.A, ``stage: straddle``) is raised: another hint may use another."""
    a = hint.attempt
    att = Attempt(a.knee, a.tolerance, a.over_single)
    p = att.applied(problem)
    laps = Laps()
    fo = footing(p, laps)
    start = atlas_start(p, fo)
    mb1 = low_multibody(p, fo)
    laps.lap("atlas_start")
    r1 = CrossingResult(fo.low, (), 0, 0.0, (), ())
    chain = Chain(p, request, fo, r1, laps)
    try:
        out = solve_from(p, fo, start, mb1, deadline, WARM_ITERATIONS, hint.solution)
    except ProblemError as exc:
        if exc.slug != "obstacle-infeasible":
            raise
        return None
    m, pose, mb, diag, info, lat, _ = out
    info["atlas_corners"] = [list(c) for c in hint.corners]
    plan = assemble(chain, ChainPlan(m, pose, mb1, mb, r1, 0), diag, info, lat)
    return plan
