"""The planner's run: the chain of Fig. 8 on each straddle, then the second stages.

The chain (:mod:`planner.pipeline.stages`) is heuristic: when its result fails a check,
the straddle is planned again with another knee bend or hip tolerance, and where the
request leaves it free, another timing of the crossing steps
(:mod:`planner.pipeline.attempts`: the attempt policy); the first plan that passes every
check is returned, the request's own straddle first. Only when no straddle gives one (and
the limits are enforced) do the second stages (:mod:`planner.pipeline.second_stages`)
reshape the chain's plans, straddle by straddle in the order of the attempts, within one
time budget; the first that passes every check is returned. The chain alone is the
paper's method and a fraction of the optimisation's cost. Else the most telling refusal.
A caller who asks for the refinement gets the returned plan optimised once more by the
second stage's problem (:mod:`planner.optimisation.refine`).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

from planner.answer.plan import FeasibilityReport, Plan
from planner.answer.schemas import PlanRequest
from planner.chain.delta import check_feasibility
from planner.errors import Problem as ProblemError
from planner.memory.atlas import Hint
from planner.memory.store import atlas_for
from planner.optimisation.refine import refine
from planner.optimisation.second_stage import wall_clock_ms
from planner.pipeline.attempts import FIRST_ITERATIONS, TIMING_RESERVE, Attempt, attempts
from planner.pipeline.second_stages import finish
from planner.pipeline.stages import Pending, chain_plan
from planner.pipeline.warm import warm_plan
from planner.problem import Problem, StepTimes

# s: by default (the library, the CLI) the second stages of one request end within this,
# what the service gives them by default (its 30 s budget less 3 s for the document,
# app.worker): a request gets the same time either way. The service passes what its own
# budget leaves. Shared between the straddles whose chain plan they reshape (see run:
# the first capped at FIRST_ITERATIONS, the later ones the time left); a solve starts
# only with ExecOptions.min_solve_time left and Ipopt is stopped at the deadline (the
# chain and the checks take well under a second). A refusal that tried both straddles
# took 33-42 s before any deadline: a 504 from the service instead of the 422.
SECOND_STAGE_BUDGET_S = 27.0
# Appended to a chain refusal under enforce_hip_range: the refusal may be due to it.
START_STEP = 0.1  # s, the resolution of the shortest standing start a refusal names
HIP_NOTE = (
    " (planned with the hip kept within its range, as enforce_hip_range asks; without it a "
    "plan may exist, with the hip's excess reported)"
)


class Attempts:
    """The straddles tried for one request: their refusals and pending second stages."""

    def __init__(self, problem: Problem, request: PlanRequest) -> None:
        self.problem, self.request = problem, request
        self.order = attempts(problem)
        self.refused: list[Attempt] = []
        self.pending: dict[Attempt, Pending] = {}
        self.chain_error: ProblemError | None = None
        self.straddle_error: ProblemError | None = None
        self.second_error: ProblemError | None = None

    def requested(self, att: Attempt) -> bool:
        """The request's own straddle sizing and timing (their chains run first)."""
        return att.tolerance == self.problem.gait.hip_tolerance and not att.retimed

    def chain(self, att: Attempt) -> Plan | None:
        """The chain's plan on this straddle, or None (its second stage, if any, pending)."""
        own = att.tolerance == self.problem.gait.hip_tolerance
        try:
            out = chain_plan(att.applied(self.problem), self.request, own)
        except ProblemError as exc:
            if exc.slug != "obstacle-infeasible":
                raise
            self._refused(att, exc)
            return None
        if isinstance(out, Pending):
            self.pending[att] = out
            self._refused(att, out.warm.refusal)
            return None
        return out

    def _refused(self, att: Attempt, exc: ProblemError) -> None:
        self.refused.append(att)
        if self.requested(att):  # a short or retimed straddle's refusal is not the request's
            if exc.extra.get("stage") == "straddle":
                self.straddle_error = exc  # the last, most permissive bend's reason
            else:
                self.chain_error = self.chain_error or exc

    def error(self) -> ProblemError:
        """The refusal: the first second stage's (it says the most), else the chain's,
        else the straddle's."""
        error = self.second_error or self.chain_error or self.straddle_error
        assert error is not None
        if (
            error is not self.straddle_error
            and self.problem.enforce_hip_range
            and "enforce_hip_range" not in error.detail
        ):
            # The chain was held to the hip's range: say so, the refusal may be due to it.
            reason = error.detail + HIP_NOTE
            error = replace(error, detail=reason, extra={**error.extra, "reason": reason})
        return error


def run(problem: Problem, request: PlanRequest, budget_s: float | None = None) -> Plan:
    """The plan (Fig. 8, then the second stages, then the refinement if asked for);
    raises an ``obstacle-infeasible`` Problem when refused. The second stages end within
    ``budget_s`` (default SECOND_STAGE_BUDGET_S)."""
    t0 = time.perf_counter()
    budget = SECOND_STAGE_BUDGET_S if budget_s is None else budget_s
    tried = Attempts(problem, request)
    hints = atlas_hints(problem)
    chain_first = not hints or hints[0].chain_first
    found: tuple[Plan, Attempt] | None = None
    spent = 0.0  # s, the atlas's warm starts took of the second stages' budget
    if not chain_first:
        found, spent = from_atlas(problem, request, hints, t0 + budget)
    if found is None:
        for att in tried.order:
            if tried.requested(att) and (plan := tried.chain(att)) is not None:
                found = (plan, att)
                break
        else:
            if hints and chain_first:
                t1 = time.perf_counter()
                found, spent = from_atlas(problem, request, hints, t1 + budget)
            if found is None:
                # (the budget starts once the request's own chains have run, as without
                # an atlas: what a failed warm start took is taken from it)
                found = second_stages(tried, budget - spent)
    if found is None:
        raise too_short_a_start(problem, request, tried.error())
    plan, used = found
    if problem.refine.enabled:
        plan = refined(plan, problem.refine.max_wall_time)
    d = plan.diagnostics
    d["straddle_knee_min_deg"] = round(math.degrees(used.knee), 1)
    d["straddle_hip_tolerance"] = used.tolerance
    d["straddles_refused_deg"] = [
        a.label()["knee_min_deg"] for a in tried.refused if tried.requested(a)
    ]
    d["straddles_refused"] = [a.label() for a in tried.refused]
    d["timings_ms"]["total_with_retries"] = round((time.perf_counter() - t0) * 1000, 3)
    return plan


def atlas_hints(problem: Problem) -> list[Hint]:
    """The atlas's warm starts for this problem (planner.memory), or none: no atlas
    serves its robot, sample time and timing, its boundary is outside the grid, or the
    request asks for none (``atlas: false``, another ``swings`` than auto, the limits
    reported rather than enforced: no second stage runs then, or the sagittal plane alone:
    the research mode keeps the paper's chain and today's starts). One per straddle its
    cell's corners used (planner.memory.atlas.Atlas.hints)."""
    if not problem.atlas or problem.limits != "enforce" or problem.swings != "auto":
        return []
    if problem.plane != "3d":  # (an atlas is solved in 3-D: its rows, its checks)
        return []
    atlas = atlas_for(problem.robot, problem.sample_time, problem.gait.times.over_single)
    if atlas is None:
        return []
    b = problem.boundary
    return atlas.hints(b.top, b.x1 - b.x0)


def from_atlas(
    problem: Problem, request: PlanRequest, hints: list[Hint], deadline: float
) -> tuple[tuple[Plan, Attempt] | None, float]:
    """The plan warm-started from the atlas (planner.pipeline.warm), with its straddle:
    the hints in turn (one per straddle of the cell's corners, rarely more than two)
    until one gives a plan. Between nodes the boundary's own straddle may be refused
    (§IV.A, a few ms) or one straddle's blend be far from a solution (dropped at once,
    planner.optimisation.solve.WARM_GIVE_UP) where the other's is near one: on 0.10 x
    0.20 m the short straddle's hint was dropped in 0.15 s and the 25 deg one's gave the
    plan in 0.23 s. With the seconds it took."""
    t0 = time.perf_counter()
    for hint in hints:
        try:
            plan = warm_plan(problem, request, hint, deadline)
        except ProblemError as exc:
            if exc.slug == "obstacle-infeasible" and exc.extra.get("stage") == "straddle":
                continue
            raise
        if plan is None:
            continue
        a = hint.attempt
        return (plan, Attempt(a.knee, a.tolerance, a.over_single)), time.perf_counter() - t0
    return None, time.perf_counter() - t0


def second_stages(tried: Attempts, budget: float) -> tuple[Plan, Attempt] | None:
    """The second stages in the attempts' order, within ``budget`` s; a short or retimed
    straddle's chain runs only when its turn comes (it costs 0.2 s; its own plan may pass
    every check). The first may take FIRST_ITERATIONS Ipopt iterations (not a share of
    the time, which would depend on the machine), the others what it leaves, in turn; the
    stages before a retimed attempt leave it TIMING_RESERVE of the budget."""
    deadline = time.perf_counter() + budget
    order = tried.order
    last_retimed = max((i for i, a in enumerate(order) if a.retimed), default=-1)
    first = True  # no second stage has run yet
    for i, att in enumerate(order):
        if not tried.requested(att) and (plan := tried.chain(att)) is not None:
            return plan, att
        if att not in tried.pending:
            continue
        cap = FIRST_ITERATIONS if first and i + 1 < len(order) else None
        first = False
        ends = deadline - TIMING_RESERVE * budget if i < last_retimed else deadline
        try:
            plan = finish(tried.pending[att], ends, cap)
        except ProblemError as exc:
            if exc.slug != "obstacle-infeasible":
                raise
            tried.second_error = tried.second_error or exc
            continue
        tried.refused.remove(att)
        return plan, att
    return None


def too_short_a_start(problem: Problem, request: PlanRequest, error: ProblemError) -> ProblemError:
    """A refusal whose ZMP left the support region while the robot still stood before its
    first step names that phase (``gait.step_times.start``) and the shortest start with
    which the ZMP stays inside the soles there (``shortest_start``, to START_STEP s; None
    when even the default start does not): the preview (§II) starts the CoG at rest and
    looks ``preview.horizon`` ahead, so a first step nearer than that asks the CoG to move
    at once (tried as a new user would, 0.2 s gave "by 0.629 m at t = 0.000 s" and no
    more). Probed by bisection over the chain alone (``limits: report``, no second stage:
    about 0.2 s a probe)."""
    times = problem.gait.times
    exit_t = error.extra.get("zmp_exit_t")
    if exit_t is None or exit_t >= times.start:
        return error

    def stands(n: int) -> bool:  # the ZMP stays inside the soles before the first step
        start = round(n * START_STEP, 6)
        gait = replace(problem.gait, times=replace(times, start=start))
        try:
            chain_plan(replace(problem, gait=gait, limits="report"), request)
        except ProblemError as exc:
            t = exc.extra.get("zmp_exit_t")
            return t is None or t >= start
        return True

    lo = math.floor(times.start / START_STEP + 1e-9)  # its start (or just below) fails
    hi = max(lo + 1, math.ceil(StepTimes().start / START_STEP - 1e-9))
    shortest = None
    if stands(hi):
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (lo, mid) if stands(mid) else (mid, hi)
        shortest = round(hi * START_STEP, 6)
    reason = (
        f"{error.detail}; the robot stands {times.start:g} s before its first step "
        f"(gait.step_times.start): too short for the preview to get its CoG moving (it looks "
        f"{problem.preview.horizon:g} s ahead and starts at rest)"
    )
    if shortest is not None:
        reason += f"; with {shortest:g} s or more it stays inside the soles while the robot stands"
    extra = {**error.extra, "reason": reason, "shortest_start": shortest}
    return replace(error, detail=reason, extra=extra)


def refined(plan: Plan, max_wall_time: float) -> Plan:
    """The plan optimised once more by the second stage's problem (its cost, its limits,
    its checks), or the plan itself with the reason, in ``refinement``."""
    out = refine(plan.problem, plan.gait, plan.final, plan.mb_first, plan.zmp_ref, max_wall_time)
    diag = {**plan.diagnostics, **out.diagnostics}
    # every wall-clock figure among the timings (so in Server-Timing too)
    timings = {**plan.diagnostics["timings_ms"], "refine": out.elapsed_ms}
    diag["timings_ms"] = {**timings, **wall_clock_ms(out.info, "refine")}
    if out.motion is None or out.pose is None or out.mb is None:
        return replace(plan, diagnostics=diag, refinement=out.info)
    return replace(
        plan,
        final=out.motion,
        pose=out.pose,
        mb_final=out.mb,
        diagnostics=diag,
        refinement=out.info,
        lateral=out.lateral,
    )


def feasibility_report(
    problem: Problem, request: PlanRequest, budget_s: float | None = None
) -> FeasibilityReport:
    """Can it be stepped over? The straddle (§IV.A) decides most refusals in a few ms,
    but the crossing swings can still fail their checks, so "feasible" here means the
    whole analytic chain produced a plan that passes every check: the same answer
    ``POST /v1/plan`` gives, at the cost of computing it."""
    t0 = time.perf_counter()
    f = check_feasibility(problem)
    if f.feasible:
        try:
            f = run(problem, request, budget_s).feasibility
        except ProblemError as exc:
            if exc.slug != "obstacle-infeasible":
                raise
            f = replace(f, feasible=False, reason=exc.detail)
    return FeasibilityReport(f, {"total": round((time.perf_counter() - t0) * 1000, 3)})
