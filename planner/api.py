"""The Python entry points shared by the CLI and the HTTP service.

``plan(request) -> Plan`` and ``feasibility(request) -> FeasibilityReport`` take the
contract's request (a :class:`~planner.answer.schemas.PlanRequest`, a mapping, or JSON text)
and raise :class:`~planner.errors.Problem` for anything a client sent wrong.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import orjson
from pydantic import ValidationError

from planner.answer.schemas import PlanRequest, to_problem
from planner.errors import Problem, invalid_robot, validation_problem
from planner.robot.model import RobotModelError

RequestLike = PlanRequest | Mapping[str, Any] | bytes | str


def parse_request(data: RequestLike) -> PlanRequest:
    """Validate a request; 422 problem on any invalid input (never echoes the input)."""
    if isinstance(data, PlanRequest):
        return data
    try:
        if isinstance(data, bytes | str):
            return PlanRequest.model_validate_json(data)
        return PlanRequest.model_validate(data)
    except ValidationError as exc:
        errors: list[dict[str, Any]] = [dict(e) for e in exc.errors(include_input=False)]
        raise validation_problem(errors) from None


def _problem(req: PlanRequest):
    try:
        return to_problem(req)
    except RobotModelError as exc:
        raise invalid_robot(exc.loc, exc.msg) from None


def plan(request: RequestLike, second_stage_budget_s: float | None = None):
    """The plan document for a request (see ``planner.answer.plan.Plan.document``).
    ``second_stage_budget_s``: the seconds the second stage may take (default
    ``planner.pipeline.SECOND_STAGE_BUDGET_S``; the service passes what its time budget
    leaves)."""
    from planner.pipeline.run import run

    req = parse_request(request)
    return run(_problem(req), req, second_stage_budget_s)


def feasibility(request: RequestLike, second_stage_budget_s: float | None = None):
    """The feasibility answer: the straddle, then the whole plan (see
    ``planner.pipeline.feasibility_report``; ``second_stage_budget_s`` as for :func:`plan`)."""
    from planner.pipeline.run import feasibility_report

    req = parse_request(request)
    return feasibility_report(_problem(req), req, second_stage_budget_s)


# The request whose caches warm-up fills: the paper's case, with each warmed robot.
WARMUP_OBSTACLE = {"height": 0.2, "width": 0.05, "distance": 1.0}


def warmup(refine: bool = False, robots: tuple[str, ...] = ("hrp2",)) -> None:
    """Fill the per-process caches a first request would otherwise pay for: preview
    gains, the δ_DS table, the URDF-based built-in robots (Talos: about a second, when the
    robots extra is installed), the second stage's compiled node functions (from the disk
    cache; compiled into it first when it has none, 5-7 s) and its NLPs for the default
    step times of the built-in ``robots``. The NLPs serve every robot (the robot's numbers
    are parameters), so ``robots`` adds only each robot's own gains, table and step times;
    ``refine`` is accepted for the settings' sake (the refinement runs on the same NLPs)."""
    from planner.chain.delta import check_feasibility
    from planner.optimisation.kernels import kernels
    from planner.robot.builtin import builtin_robots

    keep_freed_memory()
    builtin_robots()
    kernels()
    problem = _problem(parse_request({"obstacle": WARMUP_OBSTACLE}))
    check_feasibility(problem)
    for name in robots:
        _warm_second_stage(name)
    if refine and "hrp2" not in robots:
        _warm_second_stage("hrp2")


# glibc's mallopt parameter: allocations from this size on are mmapped (and unmapped on
# free) instead of served from the heap.
M_MMAP_THRESHOLD = -3


def keep_freed_memory() -> bool:
    """Have glibc serve large blocks from the heap and keep them for reuse (mallopt), in a
    process that plans again and again; False where there is no glibc.

    By default glibc maps every block above a threshold freshly from the kernel and
    returns it on free, so the next plan's arrays (and Ipopt's and MUMPS's work space) are
    faulted in, page by page, zeroed, again. Measured on the paper's case once its NLP
    no longer held a gigabyte (bench/executable.py, 2 cores): the chain alone 0.19 s with
    the default, 0.12 s with a threshold of 1 GB; end to end 0.94 s against 0.57 s; the
    resident set of a worker after six plans 228 MB against 216 MB (what is kept is reused,
    not added to)."""
    import ctypes

    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return False
    return bool(libc.mallopt(M_MMAP_THRESHOLD, 1 << 30))


def _warm_second_stage(robot: str) -> None:
    """The second stage's NLPs for a built-in robot's default step times, with the settled
    solvers of the low swings' start, and for the faster crossing a refused request may
    try (planner.problem.CROSSING_TIMES): about 0.2 s each, shared with every robot whose
    step times have the same phase structure; and the robot's atlas of solved problems."""
    import planner.problem
    from planner.chain.delta import check_feasibility
    from planner.chain.footholds import gait_for
    from planner.memory.store import atlas_for
    from planner.optimisation.grid import ExecOptions
    from planner.optimisation.nlp import Formulation, formulation_for
    from planner.pipeline.attempts import attempts

    def built(p: planner.problem.Problem) -> Formulation:
        gait = gait_for(p, check_feasibility(p))
        return formulation_for(gait, p.sample_time, ExecOptions())[0]

    problem = _problem(parse_request({"obstacle": WARMUP_OBSTACLE, "robot": robot}))
    # the robot's atlas, read once (planner.memory.store: about 50 ms)
    atlas_for(problem.robot, problem.sample_time, problem.gait.times.over_single)
    default = built(problem)
    for warm in (False, True):
        default.settled_solver(warm)
    default.atlas_solver(True)
    for att in attempts(problem):
        if att.retimed:
            built(att.applied(problem))


def dumps(doc: Any) -> bytes:
    """Compact, deterministic JSON (numpy arrays included); non-finite numbers refused."""
    return orjson.dumps(doc, option=orjson.OPT_SERIALIZE_NUMPY)


__all__ = [
    "Problem",
    "dumps",
    "feasibility",
    "keep_freed_memory",
    "parse_request",
    "plan",
    "warmup",
]
