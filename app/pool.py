"""The planner process pool: admission control (503), time budgets (504) and readiness.

Why a process pool: planning is CPU-bound numpy/CasADi code holding the GIL, so threads add
no throughput and would stall the event loop; one process per core does.

Admission: at most ``workers + queue_depth`` tasks are admitted at once (the *capacity*). A
request that finds no free slot is answered 503 at once instead of queueing without bound.
A slot is held until the worker has really finished the task, not merely until the client
got its answer: a task past its time budget (504) still occupies its worker, and counting it
keeps the bound honest. Tasks still waiting in the queue when their deadline passes are
cancelled, or skipped by the worker when they come up.

All counters are touched on the event loop thread only; executor callbacks hop back onto it
with ``call_soon_threadsafe``.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from app.problems import internal_error, time_budget_exceeded
from app.worker import BLAS_THREAD_VARS, Kind, Options, Outcome, compute, init_worker, ping

log = logging.getLogger("stepover.pool")

ExecutorFactory = Callable[[int, Callable[..., None], tuple[Any, ...]], Executor]

# spawn, not fork: the server process runs an event loop and threads, which fork does not
# copy safely; a spawned worker also imports numpy fresh, under the pinned BLAS variables.
_CTX = multiprocessing.get_context("spawn")


def process_executor(
    workers: int, initializer: Callable[..., None], initargs: tuple[Any, ...]
) -> Executor:
    """The production executor: ``workers`` spawned processes with BLAS pinned to 1 thread."""
    # Spawned children inherit os.environ at spawn time, and the pool spawns lazily, so the
    # variables must stay set. The server process itself has loaded numpy already, so this
    # does not change its own BLAS.
    for var in BLAS_THREAD_VARS:
        os.environ[var] = "1"
    return ProcessPoolExecutor(workers, mp_context=_CTX, initializer=initializer, initargs=initargs)


class Reservation:
    """Admission slots held by one request (1 for a plan, up to the batch size for a batch).

    At most ``slots`` of its tasks are in the executor at once. When the request is done,
    ``close`` returns the idle slots; slots of tasks still running are returned as those
    tasks finish."""

    def __init__(self, pool: PlannerPool, slots: int) -> None:
        self._pool = pool
        self.slots = slots
        self._sem = asyncio.Semaphore(slots)
        self._outstanding = 0
        self._closed = False

    async def acquire(self, timeout: float) -> bool:
        try:
            await asyncio.wait_for(self._sem.acquire(), max(timeout, 0.0))
        except TimeoutError:
            return False
        return True

    def submitted(self) -> None:
        self._outstanding += 1

    def unused(self) -> None:
        """A slot acquired but not used for a task (submission failed)."""
        self._sem.release()

    def task_done(self) -> None:
        self._outstanding -= 1
        if self._closed:
            self._pool._release(1)
        else:
            self._sem.release()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._pool._release(self.slots - self._outstanding)


class PlannerPool:
    """The pool of planner workers of one app (no module-level state: tests build several)."""

    def __init__(
        self,
        workers: int,
        capacity: int,
        factory: ExecutorFactory = process_executor,
        warm_refine: bool = False,
    ) -> None:
        self.workers = workers
        self.capacity = capacity
        self.warm_refine = warm_refine
        self._factory = factory
        self._executor: Executor | None = None
        self._ready: Any = None
        self._in_flight = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self.restarts = 0

    # Life cycle --------------------------------------------------------------------------
    def start(self) -> None:
        """Start the workers (call on the event loop); they warm up in the background."""
        if self._executor is not None:
            return
        self._loop = asyncio.get_running_loop()
        self._ready = _CTX.Value("i", 0)
        self._executor = self._factory(self.workers, init_worker, (self._ready, self.warm_refine))
        # The executor spawns processes on demand; one start-up task per worker starts all
        # of them now, so warm-up happens before traffic instead of on the first requests.
        for _ in range(self.workers):
            self._executor.submit(ping, self._ready, self.workers)

    def shutdown(self) -> None:
        executor, self._executor = self._executor, None
        if executor is None:
            return
        executor.shutdown(wait=False, cancel_futures=True)
        # Tasks left running are ones whose clients already had a 504; do not let them hold
        # up the exit. (_processes is private, hence the guarded lookup.)
        for proc in list((getattr(executor, "_processes", None) or {}).values()):
            proc.terminate()

    def _restart(self, broken: Executor) -> None:
        if self._executor is not broken:
            return  # another request has restarted it already
        log.error("planner pool broken (a worker died); starting a new one")
        self.restarts += 1
        self.shutdown()
        self.start()

    # State -------------------------------------------------------------------------------
    @property
    def started(self) -> bool:
        return self._executor is not None

    @property
    def ready(self) -> bool:
        """True once every worker has finished its warm-up."""
        return self._executor is not None and int(self._ready.value) >= self.workers

    @property
    def ready_workers(self) -> int:
        return 0 if self._ready is None else int(self._ready.value)

    @property
    def in_flight(self) -> int:
        return self._in_flight

    # Admission ---------------------------------------------------------------------------
    def reserve(self, wanted: int) -> Reservation | None:
        """Up to ``wanted`` slots (at least one), or None when the pool is saturated."""
        free = self.capacity - self._in_flight
        if free <= 0:
            return None
        granted = min(wanted, free)
        self._in_flight += granted
        return Reservation(self, granted)

    def _release(self, n: int) -> None:
        self._in_flight -= n

    def _on_loop(self, callback: Callable[[], None]) -> Callable[[Future[Any]], None]:
        loop = self._loop

        def done(_: Future[Any]) -> None:
            if loop is None:
                return
            try:
                loop.call_soon_threadsafe(callback)
            except RuntimeError:
                pass  # the loop has closed (shutdown): nothing left to account for

        return done

    # Running -----------------------------------------------------------------------------
    async def run(self, res: Reservation, kind: Kind, request: Any, opts: Options) -> Outcome:
        """Run one task under a reservation, within ``opts.deadline``; never raises."""
        timeout = time_budget_exceeded(opts.budget_s)
        if not await res.acquire(opts.deadline - time.monotonic()):
            return Outcome.of_problem(timeout)
        if self._executor is None:
            self.start()
        executor = self._executor
        assert executor is not None
        try:
            fut = executor.submit(compute, kind, request, opts)
        except (BrokenProcessPool, RuntimeError):
            res.unused()
            self._restart(executor)
            return Outcome.of_problem(internal_error())
        res.submitted()
        fut.add_done_callback(self._on_loop(res.task_done))
        try:
            return await asyncio.wait_for(
                asyncio.wrap_future(fut), max(opts.deadline - time.monotonic(), 0.0)
            )
        except TimeoutError:
            # wait_for has cancelled the future: that removes it if it was still queued; a
            # running task cannot be stopped, and its slot comes back when it finishes.
            return Outcome.of_problem(timeout)
        except BrokenProcessPool:
            self._restart(executor)
            return Outcome.of_problem(internal_error())
