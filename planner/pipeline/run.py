"""The whole chain of the foot trajectory planner (paper §IV.D, Figs. 2 and 8).

feasibility (§IV.A) → footholds and ZMP reference → hip-height profile → first preview
(cart-table) → P1/P2 and base polynomials (B2, eq. 5) → IK and collision checks →
hip-height variation (eq. 6) → adapter (B3, eqs. 7-9) → multibody ZMP → second preview
on ΔZMP → B2 and B3 again on the corrected hip → final IK → checks on every sample.

The foot planner between the loops is :mod:`planner.crossing`. The result is checked, not
trusted (:mod:`planner.checks`): every leg outline against the safety boundary at every
sample, the knees against q_min, the joints, the ZMP against the support region. A plan
that fails a check is refused with the reason (HTTP 422), never returned.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from planner import delta as delta_table
from planner.checks import support_interval as support_interval  # re-exported: planner.refine
from planner.checks import verify
from planner.crossing import CrossingResult, plan_crossings
from planner.dynamics import joint_torques
from planner.errors import Problem as ProblemError
from planner.errors import infeasible
from planner.feasibility import Feasibility, solve
from planner.footholds import Gait, Kind, Side, Step, build_gait, other, sample_times, zmp_reference
from planner.kinematics import KinematicsError, LegAngles, Pose, joints_from_angles, leg_fk
from planner.motion import (
    FootTrack,
    Motion,
    legs,
    low_crossing_swings,
    normal_swing_tracks,
    standing_cog_offset,
)
from planner.multibody import MultibodyMotion, multibody, second_derivative, second_loop
from planner.points import rest_to_rest
from planner.polynomials import boundary, fit
from planner.preview import PreviewGains, preview, preview_gains
from planner.problem import Problem
from planner.robot import RobotModel, robot_to_dict
from planner.schemas import PlanRequest, filled_request
from planner.straddles import (
    FIRST_ITERATIONS,
    LOW_FIRST_GRACE,
    LOW_FIRST_ITERATIONS,
    MET_ITERATIONS,
    TIMING_RESERVE,
    Attempt,
    attempts,
)


def gains_for(problem: Problem) -> PreviewGains:
    pv, T = problem.preview, problem.sample_time
    zc = round(problem.robot.com_height_nominal(), 6)
    return preview_gains(zc, T, Qe=pv.Qe, R=pv.R, NL=max(1, round(pv.horizon / T)))


def check_feasibility(problem: Problem) -> Feasibility:
    """§IV.A with the δ_DS table of this robot, step times and preview settings."""
    return solve(problem, delta_table.table_for(table_key(problem)))


def table_key(problem: Problem) -> delta_table.TableKey:
    g, robot = gains_for(problem), problem.robot
    return delta_table.TableKey(
        zc=g.zc,
        T=g.T,
        R=g.R,
        c0=round(standing_cog_offset(robot), 6),
        zmp_offset=round(0.5 * (robot.foot.toe - robot.foot.heel), 6),
        roll=problem.gait.zmp_roll,
        times=problem.gait.times,
    )


# Footholds --------------------------------------------------------------------------
def step_over_footholds(problem: Problem, f: Feasibility) -> list[tuple[Side, float, Kind]]:
    """Approach steps (at most nominal, evened out), then the step-over sequence."""
    first: Side = problem.first_leg
    second = other(first)
    s_n = problem.gait.nominal_step
    x_r, x_f = f.rear_ankle_x, f.front_ankle_x
    n = math.ceil(x_r / s_n - 1e-9) if x_r > 1e-3 else 0
    holds: list[tuple[Side, float, Kind]] = []
    foot = first if n % 2 == 1 else second  # the last approach step is the first leg's
    for k in range(1, n + 1):
        holds.append((foot, x_r * k / n, "approach"))
        foot = other(foot)
    holds += [
        (second, x_r, "before"),
        (first, x_f, "first_over"),
        (second, x_f, "second_over"),
        (first, x_f + s_n, "after"),
        (second, x_f + s_n, "closing"),
    ]
    return holds


def gait_for(problem: Problem, f: Feasibility) -> Gait:
    """Every step of the plan (approach, step-over sequence) with its times."""
    robot = problem.robot
    offset = 0.5 * (robot.foot.toe - robot.foot.heel)
    holds = step_over_footholds(problem, f)
    return build_gait(holds, problem.gait.times, offset, roll=problem.gait.zmp_roll)


def hip_height_profile(robot: RobotModel, gait: Gait, t: np.ndarray, z_ds: float) -> np.ndarray:
    """Nominal height, to Z_hDS over the step before, back over the step after (quintics
    at rest at both ends, spread over the whole step so the ZMP is disturbed little)."""
    zn = robot.hip_height_nominal
    before = next(s for s in gait.steps if s.kind == "before")
    after = next(s for s in gait.steps if s.kind == "after")
    a0, a1 = before.t_lift - before.double, before.t_land
    b0, b1 = after.t_lift - after.double, after.t_land
    up = fit(a0, a1, boundary(a0, zn) + boundary(a1, z_ds))
    down = fit(b0, b1, boundary(b0, z_ds) + boundary(b1, zn))
    return np.select([t <= a0, t < a1, t <= b0, t < b1], [zn, up(t), z_ds, down(t)], zn)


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

    def document(self) -> dict[str, Any]:
        return plan_document(self)


# s: by default (the library, the CLI) the second stages of one request end within this,
# what the service gives them by default (its 30 s budget less 3 s for the document,
# app.worker): a request gets the same time either way. The service passes what its own
# budget leaves. Shared between the straddles whose chain plan they reshape (see run:
# the first capped at FIRST_ITERATIONS, the later ones the time left); a solve starts
# only with ExecOptions.min_solve_time left and Ipopt is stopped at the deadline (the
# chain and the checks take well under a second). A refusal that tried both straddles
# took 33-42 s before any deadline: a 504 from the service instead of the 422.
SECOND_STAGE_BUDGET_S = 27.0
EXTRA_LOOPS = 5  # repetitions of (second loop, re-run) at most
EXTRA_LOOP_ABOVE = 0.004  # m, ZMP error above which they are tried
# Appended to a chain refusal under enforce_hip_range: the refusal may be due to it.
HIP_NOTE = (
    " (planned with the hip kept within its range, as enforce_hip_range asks; without it a "
    "plan may exist, with the hip's excess reported)"
)


def run(problem: Problem, request: PlanRequest, budget_s: float | None = None) -> Plan:
    """The plan (Fig. 8, then the second stage); raises an ``obstacle-infeasible``
    Problem when refused.

    The chain is heuristic: when its result fails a check, the straddle is planned again
    with another knee bend (a longer, lower or a shorter, higher straddle) or hip
    tolerance (:func:`attempts`) and the chain rerun; the first plan that passes every
    check is returned, the request's own tolerance first. Only when no straddle gives one
    (and the limits are enforced) does the second stage reshape the chain's plans,
    straddle by straddle in the order of :func:`attempts`, the first that passes every
    check returned: the chain alone is the paper's method and a fraction of the
    optimisation's cost. Else the first refusal. The second stages end within
    ``budget_s`` (default SECOND_STAGE_BUDGET_S): the first may take FIRST_ITERATIONS
    Ipopt iterations (not a share of the time, which would depend on the machine), the
    others what it leaves, in turn."""
    chain_error: ProblemError | None = None
    straddle_error: ProblemError | None = None
    second_error: ProblemError | None = None
    t0 = time.perf_counter()
    own = problem.gait.hip_tolerance
    refused: list[Attempt] = []
    # attempt -> its second stage, given a deadline and an iteration cap (None: none)
    pending: dict[Attempt, Callable[[float, int | None], Plan]] = {}

    def requested(att: Attempt) -> bool:
        """The request's own straddle sizing and timing (their chains run first)."""
        return att.tolerance == own and not att.retimed

    def chain(att: Attempt) -> Plan | None:
        """The chain's plan on this straddle, or None (its second stage, if any, pending)."""
        nonlocal chain_error, straddle_error

        def defer(finish: Callable[[float, int | None], Plan]) -> None:
            pending[att] = finish

        try:
            return _run_once(att.applied(problem), request, defer, att.tolerance == own)
        except ProblemError as exc:
            if exc.slug != "obstacle-infeasible":
                raise
            refused.append(att)
            if requested(att):  # a short or retimed straddle's refusal is not the request's
                if exc.extra.get("stage") == "straddle":
                    straddle_error = exc  # the last, most permissive bend's reason
                else:
                    chain_error = chain_error or exc
            return None

    order = attempts(problem)
    plan: Plan | None = None
    used: Attempt | None = None
    for att in order:
        if requested(att) and (plan := chain(att)) is not None:
            used = att
            break
    else:
        # The second stages; a short or retimed straddle's chain runs only when its turn
        # comes (it costs 0.2 s; its own plan may pass every check).
        budget = SECOND_STAGE_BUDGET_S if budget_s is None else budget_s
        deadline = time.perf_counter() + budget
        # The stages before a retimed attempt leave it TIMING_RESERVE of the budget.
        last_retimed = max((i for i, a in enumerate(order) if a.retimed), default=-1)
        first = True  # no second stage has run yet
        for i, att in enumerate(order):
            if not requested(att) and (plan := chain(att)) is not None:
                used = att
                break
            if att not in pending:
                continue
            cap = FIRST_ITERATIONS if first and i + 1 < len(order) else None
            first = False
            ends = deadline - TIMING_RESERVE * budget if i < last_retimed else deadline
            try:
                plan, used = pending[att](ends, cap), att
                refused.remove(att)
                break
            except ProblemError as exc:
                if exc.slug != "obstacle-infeasible":
                    raise
                second_error = second_error or exc  # the first one's says the most
    if plan is not None and used is not None:
        if problem.refine.enabled:
            from planner.refine import refine_plan  # CasADi is loaded only when asked for

            plan = refine_plan(plan, problem.refine.max_wall_time)
        d = plan.diagnostics
        d["straddle_knee_min_deg"] = round(math.degrees(used.knee), 1)
        d["straddle_hip_tolerance"] = used.tolerance
        d["straddles_refused_deg"] = [a.label()["knee_min_deg"] for a in refused if requested(a)]
        d["straddles_refused"] = [a.label() for a in refused]
        d["timings_ms"]["total_with_retries"] = round((time.perf_counter() - t0) * 1000, 3)
        return plan
    error = second_error or chain_error or straddle_error
    assert error is not None
    if (
        error is not straddle_error
        and problem.enforce_hip_range
        and "enforce_hip_range" not in error.detail
    ):
        # The chain was held to the hip's range: say so, the refusal may be due to it.
        reason = error.detail + HIP_NOTE
        error = replace(error, detail=reason, extra={**error.extra, "reason": reason})
    raise error


def _run_once(
    problem: Problem,
    request: PlanRequest,
    defer: Callable[[Callable[[float, int | None], Plan]], None],
    own_straddle: bool = True,
) -> Plan:
    """The chain for one straddle. Where its plan breaks a check and the limits are
    enforced, its second stage is handed to ``defer`` (run later by :func:`run`) and the
    chain's refusal raised."""
    timings: dict[str, float] = {}
    t_start = clock = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal clock
        now = time.perf_counter()
        timings[name] = round((now - clock) * 1000, 3)
        clock = now

    robot = problem.robot
    gains = gains_for(problem)
    f = check_feasibility(problem)
    lap("feasibility")
    if not f.feasible:
        raise infeasible(f.reason or "infeasible", stage="straddle")
    gait = gait_for(problem, f)
    t = sample_times(gait.t_end, problem.sample_time)
    zref = zmp_reference(gait, t)
    hip_z = hip_height_profile(robot, gait, t, f.hip_height)
    tracks = normal_swing_tracks(robot, gait, t, problem.gait.swing_height)
    lap("footholds")
    c0 = standing_cog_offset(robot)
    cog1 = preview(gains, zref).x
    base = Motion(t, cog1 - c0, hip_z, np.zeros_like(t), tracks["left"], tracks["right"])
    lap("preview")
    low = low_crossing_swings(robot, gait, base, problem.boundary.top)
    no_points: ProblemError | None = None
    overstretched = False  # the chain's motion puts an ankle out of a leg's reach
    try:
        r1 = plan_crossings(problem, gait, base, hip_z, None)
    except ProblemError as exc:
        points = exc.extra.get("stage") == "points"
        if not (own_straddle and problem.limits == "enforce" and points):
            raise
        # No collision-free intermediate posture: the chain has no motion, and the
        # second stage starts from plain low swings (0.10 x 0.20 m). Not on a short
        # straddle (a shorter hip tolerance than the request's): on the grid none of
        # those was rescued, and each took 20 s to refuse an obstacle whose own
        # straddle is refused at once (0.15-0.25 x 0.20 m).
        no_points, r1 = exc, CrossingResult(low, (), 0, 0.0, (), ())
    lap("swing_adapter")
    r2: CrossingResult | None = None
    mb1: MultibodyMotion | None = None
    warm: tuple[Motion, MultibodyMotion, ProblemError] | None = None
    if no_points is not None:
        mb1 = multibody(robot, legs(robot, low, clip=True), problem.sample_time)
        warm, last, extra = (low, mb1, no_points), r1, 0
    else:
        try:
            mb1 = multibody(robot, legs(robot, r1.motion), problem.sample_time)
            dx = second_loop(gains, zref, mb1.zmp)
            lap("multibody_second_loop")
            m2 = replace(base, hip_x=base.hip_x + dx)
            r2 = plan_crossings(problem, gait, m2, hip_z, r1)
            pose = legs(robot, r2.motion)
            mb2 = multibody(robot, pose, problem.sample_time)
            lap("second_run")
        except KinematicsError as exc:
            refusal = infeasible(f"a leg cannot follow the planned motion: {exc}")
            if problem.limits != "enforce":
                raise refusal from None
            # The chain's swings exist but a leg overstretches (often by a fraction of a
            # millimetre): its latest motion is the second stage's warm start, whose reach
            # rows bring the ankles within reach. The first loop's ZMP (a diagnostic) is
            # then that of the legs solved at their reach.
            if mb1 is None:
                mb1 = multibody(robot, legs(robot, r1.motion, clip=True), problem.sample_time)
            last = r2 or r1
            warm = (last.motion, mb1, refusal)
            extra = 0
            overstretched = True
        else:
            final, pose, mb2, last, extra = _rest_of_chain(
                problem, gait, gains, base, hip_z, zref, r2, m2, pose, mb2, lap
            )
            try:
                diag = verify(problem, final, pose, mb1, mb2, zref)
            except ProblemError as exc:
                if problem.limits != "enforce" or exc.slug != "obstacle-infeasible":
                    raise
                warm = (final, mb1, exc)

    def assemble(
        final: Motion,
        pose: Pose,
        mb1: MultibodyMotion,
        mb2: MultibodyMotion,
        diag: dict[str, Any],
        second: dict[str, Any],
    ) -> Plan:
        diag["adapter_corrections"] = r1.corrections + last.corrections
        diag["adapter_corrections_second_run"] = last.corrections
        diag["extra_second_loops"] = extra
        diag["hip_height_raised"] = bool(f.hip_height_raised or last.lift > 0)
        diag["hip_lift_second_leg"] = round(last.lift, 6)
        lap("checks" if second["status"] == "not_needed" else "second_stage")
        timings["total"] = round((time.perf_counter() - t_start) * 1000, 3)
        diag["timings_ms"] = timings
        diag["stage"] = "analytic" if second["status"] == "not_needed" else "optimised"
        return Plan(
            problem,
            request,
            f,
            gait,
            t,
            zref,
            r1.motion,
            final,
            pose,
            mb1,
            mb2,
            diag,
            second=second,
        )

    if warm is None:
        return assemble(final, pose, mb1, mb2, diag, {"status": "not_needed"})
    motion, mb1_, refusal_ = warm

    def finish(deadline: float, iterations: int | None) -> Plan:
        """The second stage from the low swings and from the chain's motion in turn,
        until one passes every check. The low swings go first (``swings: auto`` and
        ``low``), with LOW_FIRST_ITERATIONS of their own, and the chain's motion gets
        ``iterations``; with ``swings: chain`` the chain's motion goes first (the low
        swings still first where it overstretches a leg: on the grid they then took 25-79
        iterations where the chain's took 120-163, or failed) and the low swings get what
        it left. Where the chain found no P1/P2 they are the only start. Refused from
        both: the refusal from the chain's motion (the low swings' first solve is capped:
        its last iterate says less). The low swings may go LOW_FIRST_GRACE past their cap
        once their rows are met. Every solve stops MET_ITERATIONS after it meets its rows,
        but those from the low swings of ``swings: low``, which run until the cost
        settles (the soles 1-5 cm over the boundary instead of 5-14)."""
        nonlocal clock
        clock = time.perf_counter()
        low_first = overstretched or problem.swings != "chain"
        if no_points is not None:
            starts = ["low"]
        elif low_first:
            starts = ["low", "chain"]
        else:
            starts = ["chain", "low"]
        errors: dict[str, ProblemError] = {}
        left = iterations
        chain = None if no_points is not None else motion  # whose hip height the low swings take
        for i, name in enumerate(starts):
            own_cap = low_first and no_points is None and i == 0
            cap = LOW_FIRST_ITERATIONS if own_cap else left
            if cap is not None and cap <= 0:
                break
            start = motion if name == "chain" else low_start(problem, gains, gait, zref, low, chain)
            grace = LOW_FIRST_GRACE if name == "low" else 0
            settle = name == "low" and problem.swings == "low"
            try:
                out = second_stage(
                    problem,
                    gait,
                    start,
                    mb1_,
                    zref,
                    refusal_,
                    deadline,
                    cap,
                    name,
                    grace,
                    None if settle else MET_ITERATIONS,
                )
            except ProblemError as exc:
                if exc.slug != "obstacle-infeasible":
                    raise
                errors.setdefault(name, exc)
                if left is not None and not own_cap:
                    left -= int(exc.extra.get("second_stage", {}).get("iterations", 0))
                continue
            return assemble(out[0], out[1], mb1_, out[2], out[3], out[4])
        raise errors.get("chain") or errors["low"]

    defer(finish)
    raise refusal_


def low_start(
    problem: Problem,
    gains: PreviewGains,
    gait: Gait,
    zref: np.ndarray,
    low: Motion,
    chain: Motion | None,
) -> Motion:
    """The second stage's start from the low swings: ``low`` (the first loop's hip with the
    low crossing swings) on the hip height of the ``chain``'s motion where it has one (its
    §IV.C hip-height variation, raised for the trailing leg), with the second preview
    loop's correction (§III, Fig. 2) on its own multibody ZMP (the legs solved at their
    reach where the low swings overstretch them) outside the second stage's window,
    blended out over the step before and in over the step after (rest to rest).

    The hip height: on the first loop's profile alone (without ΔZ_h) the trailing knee
    folded into the obstacle under the straddle's low hip, 0.10-0.14 m inside the
    boundary on 0.30 x 0.02 m, and the low swings failed the tall obstacles (0.30 x 0.02
    and 0.30 x 0.05 m then came from the chain's motion in 108 iterations, 12-23 s, the
    soles 0.35-0.40 m over the boundary; on the chain's hip height from the low swings in
    23 and 25, about 3 s, 5-7 cm). The correction outside the window: the second stage
    changes the motion inside its window only, so outside it the plan is this hip;
    without it the low starts' plans tracked the ZMP reference to 19-20 mm there (1.6 mm
    with it; 3-6 mm from the chain's motion). With it inside the window too, the grid
    lost 0.10 x 0.20 m and two obstacles came from the chain's motion instead."""
    robot = problem.robot
    m = low if chain is None else replace(low, hip_z=chain.hip_z)
    mb = multibody(robot, legs(robot, m, clip=True), problem.sample_time)
    dx = second_loop(gains, zref, mb.zmp)
    kinds = {s.kind: s for s in gait.steps}
    before, after = kinds["before"], kinds["after"]
    t = m.t
    down = rest_to_rest(np.clip((t - before.t_lift) / (before.t_land - before.t_lift), 0, 1))
    up = rest_to_rest(np.clip((t - after.t_lift) / (after.t_land - after.t_lift), 0, 1))
    return replace(m, hip_x=m.hip_x + dx * (1.0 - down + up))


def _rest_of_chain(
    problem: Problem,
    gait: Gait,
    gains: PreviewGains,
    base: Motion,
    hip_z: np.ndarray,
    zref: np.ndarray,
    r2: CrossingResult,
    m2: Motion,
    pose: Pose,
    mb2: MultibodyMotion,
    lap: Callable[[str], None],
) -> tuple[Motion, Pose, MultibodyMotion, CrossingResult, int]:
    """The repeated second loops: the repetition with the lowest ZMP error."""
    robot = problem.robot
    # The re-run's own adapter corrections are not compensated by the second loop; when
    # they leave a large ZMP error, the loop and the re-run are repeated, each time on the
    # latest result (corrections remembered), and the repetition with the lowest error is
    # kept. A repetition can make the error worse before the next one makes it better
    # (its own new corrections): stopping at the first that does not improve left
    # 0.05 x 0.20 m at 12.4 mm (3.7x below the first loop) instead of 2.7 mm.
    hip_x = m2.hip_x
    best = (float(np.abs(mb2.zmp - zref).max()), r2, pose, mb2, 0)
    last, mb_last = r2, mb2
    for i in range(EXTRA_LOOPS):
        if float(np.abs(mb_last.zmp - zref).max()) <= EXTRA_LOOP_ABOVE:
            break
        hip_x = hip_x + second_loop(gains, zref, mb_last.zmp)
        try:
            last = plan_crossings(problem, gait, replace(base, hip_x=hip_x), hip_z, last)
            pose_last = legs(robot, last.motion)
        except (ProblemError, KinematicsError):
            break
        mb_last = multibody(robot, pose_last, problem.sample_time)
        err = float(np.abs(mb_last.zmp - zref).max())
        if err < best[0]:
            best = (err, last, pose_last, mb_last, i + 1)
    _, r2, pose, mb2, extra = best
    lap("extra_loops")
    return r2.motion, pose, mb2, r2, extra


# Units of the second stage's row violations (planner.executable.nlp.Formulation.violations).
VIOLATION_UNITS = {
    "zmp": "m",
    "joint range": "rad",
    "joint speed": "of the limit",
    "joint torque": "of the limit",
    "reach": "m² of hip-ankle distance²",
    "clearance": "m",
    "floor": "m",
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
) -> tuple[Motion, Pose, MultibodyMotion, dict[str, Any], dict[str, Any]]:
    """The chain's plan broke a check (a limit, most often): the optimisation of
    :mod:`planner.executable` reshapes it; its result passes the same checks or the plan
    is refused with what stopped it. ``met_stop``: see make_executable."""
    from planner.executable import ROW_TOL, make_executable  # CasADi only when needed
    from planner.executable.nlp import STALL_FLOOR

    # From the low swings, always the settled solvers (planner.executable.nlp.SETTLED).
    low = start == "low"
    out = make_executable(problem, gait, motion, None, deadline, iterations, low, grace, met_stop)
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
    # The last solve's motion first; else the last round that met all its rows at the
    # nodes (a solve that then diverged or ran out of time leaves a last iterate whose
    # refusal says little: "the ZMP would leave the support region by 597 m").
    for i, m in enumerate(x for x in (out.motion, out.fallback) if x is not None):
        try:
            pose = legs(problem.robot, m)
            mb = multibody(problem.robot, pose, problem.sample_time)
            diag = verify(problem, m, pose, mb1, mb, zref)
            return m, pose, mb, diag, {**info, "fallback": i > 0}
        except KinematicsError as exc:
            why = f"a leg cannot follow the optimised motion: {exc}"
        except ProblemError as exc:
            if exc.slug != "obstacle-infeasible":
                raise
            why = exc.detail
    # The refusal's fields: the chain's (its reason is the detail's) and this stage's.
    extra = {k: v for k, v in chain_refusal.extra.items() if k != "reason"}
    extra["second_stage"] = info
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
        **extra,
    )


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
    for side in ("left", "right"):
        leg: LegAngles = getattr(pose, side)
        f: FootTrack = m.foot(side)  # type: ignore[arg-type]
        knee, ankle = leg_fk(robot, m.hip_x, m.hip_z, leg)
        traj[side] = {
            "knee": {"x": _p(knee[0]), "z": _p(knee[1])},
            "ankle": {"x": _p(ankle[0]), "z": _p(ankle[1])},
            "foot_pitch": _p(f.pitch),
            "support": f.support.copy(),
        }
        j = joints_from_angles(m.trunk, leg)
        for name in ("hip", "knee", "ankle"):
            q = np.asarray(getattr(j, name), dtype=float)
            vel, acc = joint_rates(q, p.problem.sample_time)
            traj["joints"][f"{side}_{name}"] = _p(q)
            traj["joint_velocities"][f"{side}_{name}"] = _r(vel)
            traj["joint_accelerations"][f"{side}_{name}"] = _r(acc)
            traj["joint_torques"][f"{side}_{name}"] = _r(tau[f"{side}_{name}"])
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
        "footholds": [_foothold(s) for s in p.gait.steps],
        "trajectory": traj,
        "diagnostics": p.diagnostics,
        "second_stage": p.second,
        "refinement": p.refinement,
    }


def _foothold(s: Step) -> dict[str, Any]:
    return {
        "foot": s.foot,
        "x": round(s.x_to, 6),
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
