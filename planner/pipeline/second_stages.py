"""The second stages of one straddle: which starts, in which order, with what share.

The chain's plan broke a check and the limits are enforced: the optimisation of
:mod:`planner.optimisation` reshapes a motion until it keeps every limit, from two
starts in turn: the low swings (:func:`planner.chain.motion.low_crossing_swings` on the
chain's hip, :func:`low_start`) and the chain's own motion. :func:`finish` runs them in
the order of :func:`start_order` until one passes every check
(:func:`planner.optimisation.second_stage.second_stage`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from planner.answer.plan import Plan
from planner.chain.footholds import Gait
from planner.chain.motion import Motion, legs
from planner.chain.points import rest_to_rest
from planner.chain.preview import PreviewGains
from planner.chain.second_loop import second_loop
from planner.errors import Problem as ProblemError
from planner.optimisation.second_stage import second_stage
from planner.pipeline.attempts import LOW_FIRST_GRACE, LOW_FIRST_ITERATIONS, MET_ITERATIONS
from planner.pipeline.stages import ChainPlan, Pending, WarmStart, assemble
from planner.problem import Problem
from planner.robot.multibody import multibody


def start_order(problem: Problem, warm: WarmStart) -> list[str]:
    """The starts in turn. The low swings go first (``swings: auto`` and ``low``), and
    with ``swings: chain`` the chain's motion does, but where it overstretches a leg (on
    the grid the low swings then took 25-79 iterations where the chain's took 120-163, or
    failed). Where the chain found no P1/P2 the low swings are the only start."""
    if warm.no_points:
        return ["low"]
    if low_first(problem, warm):
        return ["low", "chain"]
    return ["chain", "low"]


def low_first(problem: Problem, warm: WarmStart) -> bool:
    return warm.overstretched or problem.swings != "chain"


def finish(pending: Pending, deadline: float, iterations: int | None) -> Plan:
    """The second stage from each start of :func:`start_order` in turn, until one passes
    every check. A low swings' start that goes first has LOW_FIRST_ITERATIONS of its own;
    the others share ``iterations`` (None: no cap), each what the ones before left.
    Refused from both: the refusal from the chain's motion (the low swings' first solve
    is capped: its last iterate says less). The low swings may go LOW_FIRST_GRACE past
    their cap once their rows are met. Every solve stops MET_ITERATIONS after it meets its
    rows, but those from the low swings of ``swings: low``, which run until the cost
    settles (the soles 1-5 cm over the boundary instead of 5-14)."""
    chain, warm = pending.chain, pending.warm
    problem, fo = chain.problem, chain.footing
    chain.laps.restart()
    own_first = low_first(problem, warm) and not warm.no_points
    errors: dict[str, ProblemError] = {}
    left = iterations
    hips = None if warm.no_points else warm.motion  # whose hip height the low swings take
    for i, name in enumerate(start_order(problem, warm)):
        own_cap = own_first and i == 0
        cap = LOW_FIRST_ITERATIONS if own_cap else left
        if cap is not None and cap <= 0:
            break
        if name == "chain":
            start = warm.motion
        else:
            start = low_start(problem, fo.gains, fo.gait, fo.zref, fo.low, hips)
        grace = LOW_FIRST_GRACE if name == "low" else 0
        settle = name == "low" and problem.swings == "low"
        met = None if settle else MET_ITERATIONS
        try:
            out = second_stage(
                problem,
                fo.gait,
                start,
                warm.mb1,
                fo.zref,
                warm.refusal,
                deadline,
                cap,
                name,
                grace,
                met,
            )
        except ProblemError as exc:
            if exc.slug != "obstacle-infeasible":
                raise
            errors.setdefault(name, exc)
            if left is not None and not own_cap:
                left -= int(exc.extra.get("second_stage", {}).get("iterations", 0))
            continue
        m, pose, mb, diag, info, lat, _ = out
        plan = ChainPlan(m, pose, warm.mb1, mb, warm.last, warm.extra)
        return assemble(chain, plan, diag, info, lat)
    raise errors.get("chain") or errors["low"]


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
