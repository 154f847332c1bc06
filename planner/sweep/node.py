"""One atlas node: what the planner answers for one safety boundary, and the second
stage's solution from the atlas start there (planner.memory.atlas).

The node's obstacle is the boundary less :data:`MARGIN` on each side and on top, at
``distance``; it is planned as any request (``atlas: false``: an atlas is never built from
another), within the service's budget. Executable: the plan's motion is carried onto the
atlas start (:func:`planner.optimisation.solve.fitted_solution`) and solved from there
(:data:`NODE_ITERATIONS` at most, stopped as soon as its rows are met: where the carried
plan meets them, at once; Ipopt's first iterations from a cold start throw the feet up,
planner.optimisation.nlp.SETTLED), and that motion passes every check, or the node keeps
no warm start. Refused: the limit
that stops it (planner.memory.limits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from planner.answer.schemas import to_problem
from planner.api import parse_request
from planner.errors import Problem as ProblemError
from planner.memory.atlas import Attempt, Node
from planner.memory.limits import limit_of
from planner.optimisation.grid import ExecOptions
from planner.optimisation.nlp import formulation_for
from planner.optimisation.solve import fitted_solution
from planner.pipeline.attempts import STRADDLE_KNEES
from planner.pipeline.attempts import Attempt as Straddle
from planner.pipeline.run import run
from planner.pipeline.stages import Laps, footing, low_multibody
from planner.pipeline.warm import atlas_start, solve_from

MARGIN = 0.03  # m, the node obstacle's margins (horizontal and vertical)
DISTANCE = 1.0  # m, where a node's obstacle stands (the paper's case)
NODE_ITERATIONS = 150  # Ipopt iterations of the solve from the atlas start, at most
# The node's solve keeps its rows this much farther inside the limits than a plan's
# (ExecOptions' defaults: 12 mm, 4 mm, 0.5 deg, 0.92, 0.5 mm): a solution on its rows'
# bounds has neighbours across them. Warm starts blended from such solutions broke the
# hip's range by up to 0.9 deg (and the reach rows, which share the range margin through
# the knee's) and took 5-10 Ipopt iterations to come back; from 1 deg inside, two of six
# obstacles between nodes still took 8-9; from 2.5 deg, none of them took any (with
# planner.optimisation.solve.WARM_ROW_TOL).
NODE_OPTS = ExecOptions(
    zmp_margin=0.016,
    clearance=0.008,
    range_margin=math.radians(2.5),
    limit_share=0.88,
    floor=0.002,
)


@dataclass(frozen=True)
class NodeSpec:
    """What one node is planned from."""

    robot: Any  # the request's robot: a built-in name, or the contract's robot model
    height: float  # m, the boundary's top
    width: float  # m, the boundary's width
    distance: float = DISTANCE  # m


def node_request(spec: NodeSpec) -> dict[str, Any]:
    """The request a node is planned from."""
    return {
        "robot": spec.robot,
        "obstacle": {
            "height": round(spec.height - MARGIN, 9),
            "width": round(spec.width - 2 * MARGIN, 9),
            "distance": spec.distance,
        },
        "safety_margin": {"horizontal": MARGIN, "vertical": MARGIN},
        "atlas": False,
    }


def solve_node(spec: NodeSpec) -> Node:
    """The node (see the module docstring)."""
    req = parse_request(node_request(spec))
    problem = to_problem(req)
    h, w = spec.height, spec.width
    try:
        plan = run(problem, req)
    except ProblemError as exc:
        if exc.slug != "obstacle-infeasible":
            raise
        return Node(h, w, "refused", limit_of(exc.detail), exc.detail)
    d = plan.diagnostics
    knee = min(STRADDLE_KNEES, key=lambda q: abs(math.degrees(q) - d["straddle_knee_min_deg"]))
    own = problem.gait.times.over_single
    timing = plan.problem.gait.times.over_single
    att = Attempt(knee, d["straddle_hip_tolerance"], None if math.isclose(timing, own) else timing)
    status = "chain" if plan.second["status"] == "not_needed" else "optimised"
    iterations = int(plan.second.get("iterations") or 0)
    p = Straddle(att.knee, att.tolerance, att.over_single).applied(problem)
    fo = footing(p, Laps())
    start = atlas_start(p, fo)
    guess = fitted_solution(p, fo.gait, start, plan.final)
    mb1 = low_multibody(p, fo)
    solution = None
    for opts in (NODE_OPTS, None):  # (a node whose rows cannot be kept farther inside)
        try:
            out = solve_from(p, fo, start, mb1, None, NODE_ITERATIONS, guess, opts)
        except ProblemError as exc:
            if exc.slug != "obstacle-infeasible":
                raise
            continue
        solution = out[6]
        break
    free = formulation_for(fo.gait, p.sample_time, ExecOptions())[0].n_c
    return Node(h, w, status, None, None, att, iterations, solution, free)
