"""The chain of Fig. 8 for one straddle, stage by stage (paper §IV.D, Figs. 2 and 8).

feasibility (§IV.A) → footholds and ZMP reference → hip-height profile → first preview
(cart-table, §II) → P1/P2 and base polynomials (B2, eq. 5) → IK and collision checks →
hip-height variation (eq. 6) → adapter (B3, eqs. 7-9) → multibody ZMP (§III) → second
preview on ΔZMP → B2 and B3 again on the corrected hip → final IK → checks on every sample.

Each stage is a function from the stage before's typed result to its own:
:func:`footing` (the straddle, the footholds and ZMP reference, the hip-height profile
and the first preview), :func:`first_run` (the foot planner of
:mod:`planner.chain.crossing` on the first loop's hip), :func:`second_run` (multibody
ZMP, second loop, the foot planner again and :func:`extra_loops`), then the checks
(:mod:`planner.checks`). The result is checked, not trusted: a plan that fails a check is
refused with the reason (HTTP 422), never returned. Where the limits are enforced, a
chain plan that breaks one is not refused here: :func:`chain_plan` hands back the
straddle's second stage instead (:class:`Pending`), which :func:`planner.pipeline.run.run`
runs when its turn comes (:mod:`planner.pipeline.second_stages`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from planner.answer.plan import Plan
from planner.answer.schemas import PlanRequest
from planner.chain.crossing import CrossingResult, plan_crossings
from planner.chain.delta import check_feasibility
from planner.chain.feasibility import Feasibility
from planner.chain.footholds import Gait, gait_for, sample_times, zmp_reference
from planner.chain.motion import (
    Motion,
    hip_height_profile,
    legs,
    low_crossing_swings,
    normal_swing_tracks,
    standing_cog_offset,
)
from planner.chain.preview import PreviewGains, gains_for, preview
from planner.chain.second_loop import second_loop
from planner.checks.frontal import Lateral
from planner.checks.verify import verify
from planner.errors import Problem as ProblemError
from planner.errors import infeasible
from planner.optimisation.second_stage import wall_clock_ms
from planner.problem import Problem
from planner.robot.kinematics import KinematicsError, Pose
from planner.robot.multibody import MultibodyMotion, multibody

EXTRA_LOOPS = 5  # repetitions of (second loop, re-run) at most
EXTRA_LOOP_ABOVE = 0.004  # m, ZMP error above which they are tried


class Laps:
    """Wall-clock time per stage, ms (the plan's ``diagnostics.timings_ms``)."""

    def __init__(self) -> None:
        self.timings: dict[str, float] = {}
        self.start = self.clock = time.perf_counter()

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.timings[name] = round((now - self.clock) * 1000, 3)
        self.clock = now

    def restart(self) -> None:
        """The next lap starts now (a deferred second stage runs later than its chain)."""
        self.clock = time.perf_counter()

    def total(self) -> dict[str, float]:
        self.timings["total"] = round((time.perf_counter() - self.start) * 1000, 3)
        return self.timings


@dataclass(frozen=True)
class Footing:
    """The first stages: the straddle (§IV.A), footholds and ZMP reference (Fig. 3), the
    hip-height profile and the first preview loop (cart-table, §II)."""

    feasibility: Feasibility
    gains: PreviewGains
    gait: Gait
    zref: np.ndarray  # m, the ZMP reference at every sample
    hip_z: np.ndarray  # m, the hip-height profile (to Z_hDS over the straddle)
    base: Motion  # the first loop's hip on hip_z, normal swings outside the crossing
    low: Motion  # base with plain low crossing swings: the second stage's other start

    @property
    def t(self) -> np.ndarray:  # s, the sample times
        return self.base.t


@dataclass(frozen=True)
class ChainPlan:
    """The chain's plan after its last stage, before the checks."""

    final: Motion
    pose: Pose
    mb1: MultibodyMotion  # the first loop's multibody ZMP
    mb2: MultibodyMotion  # the final motion's
    last: CrossingResult  # the foot planner's run that gave ``final``
    extra: int  # (second loop, re-run) repetitions beyond the first, kept


@dataclass(frozen=True)
class WarmStart:
    """Where the second stage starts when the chain gives no plan that passes its checks."""

    motion: Motion  # the chain's latest motion (the low swings where it has none)
    mb1: MultibodyMotion  # the first loop's multibody ZMP (a diagnostic of every plan)
    refusal: ProblemError  # what the chain's plan broke
    last: CrossingResult  # the foot planner's latest run
    extra: int  # extra (second loop, re-run) repetitions kept
    no_points: bool  # the chain found no P1/P2: the low swings are the only start
    overstretched: bool  # the chain's motion puts an ankle out of a leg's reach


@dataclass(frozen=True)
class Chain:
    """One straddle's run of the chain: what every plan made from it shares."""

    problem: Problem
    request: PlanRequest
    footing: Footing
    r1: CrossingResult  # the foot planner's first run (on the first loop's hip)
    laps: Laps


@dataclass(frozen=True)
class Pending:
    """A straddle whose chain plan broke a check: its second stage, run when its turn
    comes (:func:`planner.pipeline.second_stages.finish`)."""

    chain: Chain
    warm: WarmStart


def footing(problem: Problem, laps: Laps) -> Footing:
    """Feasibility (§IV.A), footholds and ZMP reference, hip height, first preview."""
    robot = problem.robot
    gains = gains_for(problem)
    f = check_feasibility(problem)
    laps.lap("feasibility")
    if not f.feasible:
        raise infeasible(f.reason or "infeasible", stage="straddle")
    gait = gait_for(problem, f)
    t = sample_times(gait.t_end, problem.sample_time)
    zref = zmp_reference(gait, t)
    hip_z = hip_height_profile(robot, gait, t, f.hip_height)
    tracks = normal_swing_tracks(robot, gait, t, problem.gait.swing_height)
    laps.lap("footholds")
    c0 = standing_cog_offset(robot)
    cog1 = preview(gains, zref).x
    base = Motion(t, cog1 - c0, hip_z, np.zeros_like(t), tracks["left"], tracks["right"])
    laps.lap("preview")
    low = low_crossing_swings(robot, gait, base, problem.boundary.top)
    return Footing(f, gains, gait, zref, hip_z, base, low)


def low_multibody(problem: Problem, fo: Footing) -> MultibodyMotion:
    """The first loop's multibody ZMP with the low swings (a diagnostic of every plan that
    starts from them; the legs solved at their reach where the low swings overstretch)."""
    robot = problem.robot
    return multibody(robot, legs(robot, fo.low, clip=True), problem.sample_time)


def first_run(
    problem: Problem, fo: Footing, own_straddle: bool
) -> tuple[CrossingResult, ProblemError | None]:
    """The foot planner on the first loop's hip (P1/P2, B2, eq. 6, B3). Where it finds no
    collision-free intermediate posture on the request's own straddle with the limits
    enforced, the low swings stand in for its motion, with the refusal: the second stage
    starts from them (0.10 x 0.20 m). Not on a short straddle (a shorter hip tolerance
    than the request's): on the grid none of those was rescued, and each took 20 s to
    refuse an obstacle whose own straddle is refused at once (0.15-0.25 x 0.20 m)."""
    try:
        return plan_crossings(problem, fo.gait, fo.base, fo.hip_z, None), None
    except ProblemError as exc:
        points = exc.extra.get("stage") == "points"
        if not (own_straddle and problem.limits == "enforce" and points):
            raise
        return CrossingResult(fo.low, (), 0, 0.0, (), ()), exc


def second_run(
    problem: Problem, fo: Footing, r1: CrossingResult, laps: Laps
) -> ChainPlan | WarmStart:
    """The multibody ZMP of the first run, the second preview loop on ΔZMP (§III), the
    foot planner again on the corrected hip, and the repetitions of :func:`extra_loops`.
    Where a leg cannot follow (often by a fraction of a millimetre) and the limits are
    enforced, the latest motion is the second stage's start, whose reach rows bring the
    ankles within reach; the first loop's ZMP (a diagnostic) is then that of the legs
    solved at their reach."""
    robot = problem.robot
    r2: CrossingResult | None = None
    mb1: MultibodyMotion | None = None
    try:
        mb1 = multibody(robot, legs(robot, r1.motion), problem.sample_time)
        dx = second_loop(fo.gains, fo.zref, mb1.zmp)
        laps.lap("multibody_second_loop")
        m2 = replace(fo.base, hip_x=fo.base.hip_x + dx)
        r2 = plan_crossings(problem, fo.gait, m2, fo.hip_z, r1)
        pose = legs(robot, r2.motion)
        mb2 = multibody(robot, pose, problem.sample_time)
        laps.lap("second_run")
    except KinematicsError as exc:
        refusal = infeasible(f"a leg cannot follow the planned motion: {exc}")
        if problem.limits != "enforce":
            raise refusal from None
        if mb1 is None:
            mb1 = multibody(robot, legs(robot, r1.motion, clip=True), problem.sample_time)
        last = r2 or r1
        return WarmStart(last.motion, mb1, refusal, last, 0, False, True)
    best = extra_loops(problem, fo, m2.hip_x, r2, pose, mb1, mb2)
    laps.lap("extra_loops")
    return best


def extra_loops(
    problem: Problem,
    fo: Footing,
    hip_x: np.ndarray,
    r2: CrossingResult,
    pose: Pose,
    mb1: MultibodyMotion,
    mb2: MultibodyMotion,
) -> ChainPlan:
    """The repeated second loops: the repetition with the lowest ZMP error."""
    robot = problem.robot
    # The re-run's own adapter corrections are not compensated by the second loop; when
    # they leave a large ZMP error, the loop and the re-run are repeated, each time on the
    # latest result (corrections remembered), and the repetition with the lowest error is
    # kept. A repetition can make the error worse before the next one makes it better
    # (its own new corrections): stopping at the first that does not improve left
    # 0.05 x 0.20 m at 12.4 mm (3.7x below the first loop) instead of 2.7 mm.
    err = float(np.abs(mb2.zmp - fo.zref).max())  # the latest repetition's ZMP error
    best = (err, r2, pose, mb2, 0)
    last, mb_last = r2, mb2
    for i in range(EXTRA_LOOPS):
        if err <= EXTRA_LOOP_ABOVE:
            break
        hip_x = hip_x + second_loop(fo.gains, fo.zref, mb_last.zmp)
        try:
            m = replace(fo.base, hip_x=hip_x)
            last = plan_crossings(problem, fo.gait, m, fo.hip_z, last)
            pose_last = legs(robot, last.motion)
        except (ProblemError, KinematicsError):
            break
        mb_last = multibody(robot, pose_last, problem.sample_time)
        err = float(np.abs(mb_last.zmp - fo.zref).max())
        if err < best[0]:
            best = (err, last, pose_last, mb_last, i + 1)
    _, r, pose, mb, extra = best
    return ChainPlan(r.motion, pose, mb1, mb, r, extra)


def chain_plan(problem: Problem, request: PlanRequest, own_straddle: bool = True) -> Plan | Pending:
    """The chain for one straddle: its plan, or (its plan breaks a check and the limits
    are enforced) its second stage, pending; raises the chain's refusal otherwise."""
    laps = Laps()
    fo = footing(problem, laps)
    r1, no_points = first_run(problem, fo, own_straddle)
    laps.lap("swing_adapter")
    chain = Chain(problem, request, fo, r1, laps)
    if no_points is not None:
        mb1 = low_multibody(problem, fo)
        return Pending(chain, WarmStart(fo.low, mb1, no_points, r1, 0, True, False))
    out = second_run(problem, fo, r1, laps)
    if isinstance(out, WarmStart):
        return Pending(chain, out)
    try:
        diag, lat = verify(problem, fo.gait, out.final, out.pose, out.mb1, out.mb2, fo.zref)
    except ProblemError as exc:
        if problem.limits != "enforce" or exc.slug != "obstacle-infeasible":
            raise
        return Pending(chain, WarmStart(out.final, out.mb1, exc, out.last, out.extra, False, False))
    return assemble(chain, out, diag, {"status": "not_needed"}, lat)


def assemble(
    chain: Chain,
    out: ChainPlan,
    diag: dict[str, Any],
    second: dict[str, Any],
    lateral: Lateral | None,
) -> Plan:
    """The plan of a motion that passed every check (``diag``: its diagnostics)."""
    fo, last = chain.footing, out.last
    diag["adapter_corrections"] = chain.r1.corrections + last.corrections
    diag["adapter_corrections_second_run"] = last.corrections
    diag["extra_second_loops"] = out.extra
    diag["hip_height_raised"] = bool(fo.feasibility.hip_height_raised or last.lift > 0)
    diag["hip_lift_second_leg"] = round(last.lift, 6)
    chain.laps.lap("checks" if second["status"] == "not_needed" else "second_stage")
    diag["timings_ms"] = chain.laps.total()
    # every wall-clock figure among the timings (so in Server-Timing too)
    diag["timings_ms"].update(wall_clock_ms(second, "second_stage"))
    diag["stage"] = "analytic" if second["status"] == "not_needed" else "optimised"
    return Plan(
        chain.problem,
        chain.request,
        fo.feasibility,
        fo.gait,
        fo.t,
        fo.zref,
        chain.r1.motion,
        out.final,
        out.pose,
        out.mb1,
        out.mb2,
        diag,
        second=second,
        lateral=lateral,
    )
