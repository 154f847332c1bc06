"""What runs inside a planner pool process: initialisation, warm-up and the planning tasks.

A task gets an already validated request and returns an :class:`Outcome` holding the final
response bytes, so the event loop only copies bytes and the CPU-bound work (planning, JSON/CSV
encoding, the finiteness check) stays in the worker. Nothing here imports FastAPI.
"""

from __future__ import annotations

import importlib
import inspect
import logging
import os
import time
from dataclasses import dataclass, field
from typing import Any, Literal

from app import render
from app.problems import (
    PROBLEM_MEDIA_TYPE,
    internal_error,
    problem_document,
    time_budget_exceeded,
)
from planner.errors import Problem

log = logging.getLogger("stepover.worker")

# One BLAS/OpenMP thread per worker: the pool already uses every core, and nested thread
# pools would only oversubscribe them. Effective only if set before numpy loads, which is
# why the pool also puts them into the environment it spawns workers with.
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

Kind = Literal["plan", "feasibility"]
Format = Literal["json", "csv", "png", "svg", "gif"]

# The pictures of a plan: media type of each format (rendered by planner.answer.figures/animation).
PICTURE_MEDIA = {"png": "image/png", "svg": "image/svg+xml", "gif": "image/gif"}


@dataclass(frozen=True)
class Options:
    """How to run and render one task (plain data: it crosses the process boundary)."""

    fmt: Format = "json"
    timings: bool = True
    deadline: float = float("inf")  # time.monotonic(): CLOCK_MONOTONIC is system-wide on Linux
    delay_s: float = 0.0  # TEST ONLY (STEPOVER_TEST_DELAY_S)
    budget_s: float = float("inf")


@dataclass(frozen=True)
class Outcome:
    """A finished task: the response status and bytes, plus what the metrics need."""

    status: int
    body: bytes
    media_type: str
    problem_slug: str | None = None
    refinement: str | None = None
    timings_ms: dict[str, float] = field(default_factory=dict)
    retry_after_s: int | None = None  # sent as Retry-After (503s)

    @staticmethod
    def of_problem(p: Problem, retry_after_s: int | None = None) -> Outcome:
        body = render.to_json(problem_document(p))
        return Outcome(p.status, body, PROBLEM_MEDIA_TYPE, p.slug, retry_after_s=retry_after_s)


def pin_blas_threads() -> None:
    for var in BLAS_THREAD_VARS:
        os.environ[var] = "1"


def init_worker(
    ready: Any,
    warm_refine: bool = False,
    warm_robots: tuple[str, ...] = ("hrp2",),
    interpreted: Any = None,
) -> None:
    """Pool initializer: pin BLAS threads, warm the planner up, then count this worker ready.

    ``ready`` is a shared ``multiprocessing.Value('i')``. A failed warm-up is logged and the
    worker stays out of the count, so /readyz keeps a broken deployment out of rotation.
    ``interpreted`` (another shared counter) counts the ready workers whose second-stage
    node functions are not compiled (no C compiler and no cache entry: slower, /readyz)."""
    pin_blas_threads()
    # A spawned worker starts with logging unconfigured; no-op where a handler exists.
    logging.basicConfig(format="%(asctime)s %(levelname)s %(name)s[%(process)d]: %(message)s")
    try:
        import planner.api

        warmup = getattr(planner.api, "warmup", None)
        if warmup is not None:
            params = inspect.signature(warmup).parameters
            kwargs: dict[str, Any] = {}
            if "refine" in params:
                kwargs["refine"] = warm_refine
            if "robots" in params:
                kwargs["robots"] = warm_robots
            warmup(**kwargs)
        else:
            # plan() imports the pipeline lazily, which takes seconds; do it here, not on the
            # first request this worker gets.
            importlib.import_module("planner.pipeline")
        slow = interpreted is not None and not _compiled()
    except Exception:
        log.exception("planner warm-up failed in worker %d", os.getpid())
        return
    if slow:
        with interpreted.get_lock():
            interpreted.value += 1
    with ready.get_lock():
        ready.value += 1


def _compiled() -> bool:
    """Whether this process's second-stage node functions are compiled (the kernels log
    why not, as a warning, when they are not)."""
    from planner.optimisation.kernels import kernels

    return kernels().compiled


def ping(ready: Any, workers: int, timeout_s: float = 60.0) -> int:
    """Start-up task, one per worker: returns once every worker is warm (or after timeout_s).

    Executors start workers on demand and hand a task to an idle worker when there is one;
    holding each worker here until all are warm makes the executor start every worker."""
    end = time.monotonic() + timeout_s
    while int(ready.value) < workers and time.monotonic() < end:
        time.sleep(0.01)
    return os.getpid()


def compute(kind: Kind, request: Any, opts: Options) -> Outcome:
    """Plan (or check feasibility) and render the response; never raises."""
    if opts.delay_s:
        time.sleep(opts.delay_s)
    if time.monotonic() > opts.deadline:
        # The client has had its 504 already; skip the work instead of burning a core on it.
        return Outcome.of_problem(time_budget_exceeded(opts.budget_s))
    try:
        return _compute(kind, request, opts)
    except Problem as p:
        return Outcome.of_problem(p)
    except Exception:
        log.exception("%s failed", kind)
        return Outcome.of_problem(internal_error())


# s: kept back from a request's time left for rendering its answer (a picture takes up to
# 2.6 s for a worker's first one, docs/viewer.md) when the planner is given the rest.
RENDER_RESERVE_S = 3.0


def second_stage_budget(opts: Options) -> float | None:
    """The seconds the planner's second stage may take: the request's time left, less the
    rendering reserve (None without a deadline: the planner's own default)."""
    left = opts.deadline - time.monotonic()
    return None if left == float("inf") else max(0.0, left - RENDER_RESERVE_S)


def _compute(kind: Kind, request: Any, opts: Options) -> Outcome:
    # Looked up at call time so tests can substitute the planner functions.
    import planner.api as api

    fn = api.plan if kind == "plan" else api.feasibility
    result = fn(request, second_stage_budget_s=second_stage_budget(opts))
    doc = result.document()
    bad = render.first_non_finite(doc)
    if bad is not None:
        # A non-finite number is the server's fault, never the client's: log it, answer 500.
        log.error("%s produced a non-finite number at %s", kind, bad)
        return Outcome.of_problem(internal_error())
    timings = render.timings_of(doc)
    refinement = None
    if kind == "plan":
        ref = doc.get("refinement")
        refinement = str(ref.get("status")) if isinstance(ref, dict) else None
    if not opts.timings:
        doc = render.without_timings(doc)
    if opts.fmt == "csv" and kind == "plan":
        body, media = render.to_csv(doc), "text/csv; charset=utf-8"
    elif opts.fmt in PICTURE_MEDIA and kind == "plan":
        body, media = render.to_picture(doc, opts.fmt), PICTURE_MEDIA[opts.fmt]
    else:
        body, media = render.to_json(doc), "application/json"
    return Outcome(200, body, media, None, refinement, timings)
