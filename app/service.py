"""The service object of one app: settings, the planner pool, metrics, and the request flow.

Routes stay thin: they read the body and call ``Service.plan`` / ``feasibility`` / ``batch``,
which admit the request (503), hand it to the pool with a deadline (504) and record metrics.
The service holds no per-request state between requests, so instances are interchangeable
behind a load balancer.
"""

from __future__ import annotations

import asyncio
import os
import time
from typing import Any

from app.errors import HTTPProblem
from app.metrics import Metrics
from app.pool import ExecutorFactory, PlannerPool, Reservation, process_executor
from app.problems import not_ready, overloaded
from app.settings import Settings
from app.worker import Format, Kind, Options, Outcome
from planner.answer.schemas import PlanRequest
from planner.errors import Problem


class Service:
    def __init__(self, settings: Settings, executor_factory: ExecutorFactory | None = None):
        self.settings = settings
        self.metrics = Metrics()
        # The workers (spawned processes) read these from their environment, as the CLI
        # does (planner.optimisation.cache and .kernels never see the settings object).
        for var, value in (
            ("STEPOVER_CACHE_DIR", settings.cache_dir),
            ("STEPOVER_COMPILER", settings.compiler),
        ):
            if value:
                os.environ[var] = value
        self.pool = PlannerPool(
            settings.workers,
            settings.capacity,
            executor_factory or process_executor,
            warm_refine=settings.warm_refine,
            retry_after_s=settings.retry_after_s,
            warm_robots=tuple(settings.warm_robots),
        )

    def options(self, fmt: Format = "json", timings: bool = True) -> Options:
        s = self.settings
        return Options(
            fmt=fmt,
            timings=timings,
            deadline=time.monotonic() + s.time_budget_s,
            delay_s=s.test_delay_s,
            budget_s=s.time_budget_s,
        )

    def _saturated(self) -> HTTPProblem:
        self.metrics.rejected.inc()
        s = self.settings
        return HTTPProblem(overloaded(s.retry_after_s), {"Retry-After": str(s.retry_after_s)})

    def _admit(self, wanted: int) -> Reservation:
        """Slots for a request, or a 503 at once: while warming up, or when saturated."""
        if not self.pool.started:
            self.pool.start()  # apps run without a lifespan (plain ASGI) start on first use
        if not self.pool.serving:
            # Queueing behind a warm-up (1.5-3 s from a filled cache; 7-10 s while the
            # first worker compiles the node functions into it) could end in 504s; a 503
            # with Retry-After sends the client elsewhere now. Once one worker is warm
            # requests are admitted: a replacement for a dead worker warms up while the
            # others serve.
            s = self.settings
            raise HTTPProblem(not_ready(), {"Retry-After": str(s.retry_after_s)})
        res = self.pool.reserve(wanted)
        if res is None:
            raise self._saturated()
        return res

    def _record(self, kind: Kind, out: Outcome) -> None:
        self.metrics.planner.labels(kind, out.problem_slug or "ok").inc()
        if out.refinement is not None:
            self.metrics.refinement.labels(out.refinement).inc()

    async def run(self, kind: Kind, request: PlanRequest, opts: Options) -> Outcome:
        """One plan or feasibility task; raises HTTPProblem(503) when warming or saturated."""
        res = self._admit(1)
        try:
            out = await self.pool.run(res, kind, request, opts)
        finally:
            res.close()
        self._record(kind, out)
        return out

    async def batch(self, items: list[PlanRequest | Problem], opts: Options) -> list[Outcome]:
        """Plans for the valid items, problems for the others, in order.

        The batch takes as many free slots as it has valid items (at least one, else 503)
        and runs that many at a time, all under the one deadline."""
        todo = [i for i, it in enumerate(items) if isinstance(it, PlanRequest)]
        results: list[Outcome | None] = [
            None if isinstance(it, PlanRequest) else Outcome.of_problem(it) for it in items
        ]
        if todo:
            res = self._admit(len(todo))
            try:
                outs = await asyncio.gather(
                    *(self.pool.run(res, "plan", items[i], opts) for i in todo)
                )
            finally:
                res.close()
            for i, out in zip(todo, outs, strict=True):
                self._record("plan", out)
                results[i] = out
        return [r for r in results if r is not None]

    def readiness(self) -> dict[str, Any]:
        return {
            "ready": self.pool.ready,
            "workers": self.pool.workers,
            "ready_workers": self.pool.ready_workers,
            "in_flight": self.pool.in_flight,
            "capacity": self.pool.capacity,
            "lost_tasks": self.pool.lost_tasks,
            "retried": self.pool.retried,
            "restarts": self.pool.restarts,
            "interpreted_workers": self.pool.interpreted_workers,
        }
