"""The planner process pool: admission control (503), time budgets (504) and readiness.

Why a process pool: planning is CPU-bound numpy/CasADi code holding the GIL, so threads add
no throughput and would stall the event loop; one process per core does.

Admission: at most ``workers + queue_depth`` tasks are admitted at once (the *capacity*). A
request that finds no free slot is answered 503 at once instead of queueing without bound.
A slot is held until the worker has really finished the task, not merely until the client
got its answer: a task past its time budget (504) still occupies its worker, and counting it
keeps the bound honest. Tasks still waiting in the queue when their deadline passes are
cancelled, or skipped by the worker when they come up.

A worker that dies (killed, out of memory, a crash in native code) costs nobody a 500:
planning is a pure function of the request, so the task it was running is submitted once
more, within the request's time budget, and if that attempt is lost too the client gets 503
``worker-lost`` with Retry-After. The production executor is pebble's ProcessPool, which
replaces a dead worker alone: the other workers keep serving while the new one warms up
(ProcessPoolExecutor breaks as a whole and fails every task in it). If the executor breaks
anyway (BrokenProcessPool, e.g. pebble's when a worker dies with no task running), it is
restarted whole and the in-flight tasks take their second attempt on the new one.

All counters are touched on the event loop thread only; executor callbacks hop back onto it
with ``call_soon_threadsafe``.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from pebble import ProcessExpired, ProcessPool

from app.problems import time_budget_exceeded, worker_lost
from app.worker import BLAS_THREAD_VARS, Kind, Options, Outcome, compute, init_worker, ping

log = logging.getLogger("stepover.pool")

ExecutorFactory = Callable[[int, Callable[..., None], tuple[Any, ...]], Executor]

# spawn, not fork: the server process runs an event loop and threads, which fork does not
# copy safely; a spawned worker also imports numpy fresh, under the pinned BLAS variables.
_CTX = multiprocessing.get_context("spawn")


# What a lost task raises: its worker died (pebble), or the whole executor broke.
LOST = (ProcessExpired, BrokenProcessPool)


class ReplacingProcessPool(Executor):
    """pebble's ProcessPool behind the ``concurrent.futures.Executor`` interface.

    A worker that dies is replaced alone (running the initializer, i.e. the warm-up, again);
    only the task it was running fails, with ``ProcessExpired``. Its futures are
    ``concurrent.futures.Future``s; cancelling a *running* one terminates its worker, so
    :meth:`PlannerPool.run` only cancels tasks still queued."""

    def __init__(
        self, workers: int, initializer: Callable[..., None], initargs: tuple[Any, ...]
    ) -> None:
        self._pool = ProcessPool(
            max_workers=workers, initializer=initializer, initargs=initargs, context=_CTX
        )

    def start(self) -> None:
        """Start every worker now (pebble starts them all with its first task)."""
        self._pool.schedule(os.getpid)

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        return self._pool.schedule(fn, args=args, kwargs=kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        # Running tasks are ended too: their clients have had their 504 already (see
        # PlannerPool.shutdown). pebble's stop() only marks the pool stopped; its join()
        # ends the workers (within 0.05 s, running or warming up). Without the join the
        # workers of a stopped pool lived on, warming up or idle, with 1.2 GB each: on a
        # restart, beside the new pool's; in the tests, 6 stray warm-ups took the CPU from
        # the next server's. Not waiting means joining on a thread of its own: the event
        # loop (a restart) must not block on pebble's threads.
        self._pool.stop()
        if wait:
            self._pool.join()
        else:
            threading.Thread(target=self._pool.join, name="pebble-join", daemon=True).start()


def process_executor(
    workers: int, initializer: Callable[..., None], initargs: tuple[Any, ...]
) -> Executor:
    """The production executor: ``workers`` spawned processes with BLAS pinned to 1 thread,
    each replaced alone when it dies."""
    # Spawned children inherit os.environ at spawn time, and replacements are spawned later,
    # so the variables must stay set. The server process itself has loaded numpy already,
    # so this does not change its own BLAS.
    for var in BLAS_THREAD_VARS:
        os.environ[var] = "1"
    return ReplacingProcessPool(workers, initializer, initargs)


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
        retry_after_s: int = 1,
        warm_robots: tuple[str, ...] = ("hrp2",),
    ) -> None:
        self.workers = workers
        self.retry_after_s = retry_after_s
        self.capacity = capacity
        self.warm_refine = warm_refine
        self.warm_robots = warm_robots
        self._factory = factory
        self._executor: Executor | None = None
        self._ready: Any = None
        self._interpreted: Any = None  # ready workers without compiled node functions
        self._in_flight = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self.restarts = 0  # whole-executor restarts
        self.lost_tasks = 0  # task attempts whose worker died (or whose executor broke)
        self.retried = 0  # of those, resubmitted

    # Life cycle --------------------------------------------------------------------------
    def start(self) -> None:
        """Start the workers (call on the event loop); they warm up in the background."""
        if self._executor is not None:
            return
        self._loop = asyncio.get_running_loop()
        self._ready = _CTX.Value("i", 0)
        self._interpreted = _CTX.Value("i", 0)
        args = (self._ready, self.warm_refine, self.warm_robots, self._interpreted)
        self._executor = self._factory(self.workers, init_worker, args)
        # Executors spawn processes on demand: start all of them now, so warm-up happens
        # before traffic instead of on the first requests. Elsewhere (tests' executors) one
        # start-up task per worker does it; pebble cannot pass the shared counter to a task.
        if isinstance(self._executor, ReplacingProcessPool):
            self._executor.start()
            return
        for _ in range(self.workers):
            self._executor.submit(ping, self._ready, self.workers)

    def shutdown(self) -> None:
        executor, self._executor = self._executor, None
        if executor is None:
            return
        # Tasks left running are ones whose clients already had a 504; do not let them hold
        # up the exit (the production executor's shutdown ends its workers, in the
        # background).
        executor.shutdown(wait=False, cancel_futures=True)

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
        # A replacement worker counts itself when warm; the dead one was taken off when its
        # task was lost (a worker that dies idle is not seen: hence the cap).
        return 0 if self._ready is None else min(int(self._ready.value), self.workers)

    @property
    def interpreted_workers(self) -> int:
        """Ready workers whose second-stage node functions are interpreted, not compiled
        (planner.optimisation.kernels: no C compiler and no cache entry; slower solves).
        A replacement counts itself again, so, like ready_workers, it is capped."""
        return (
            0
            if self._interpreted is None
            else min(int(self._interpreted.value), self.ready_workers)
        )

    @property
    def serving(self) -> bool:
        """True while at least one worker is warm: requests are admitted (the others may be
        warming up, e.g. a replacement for a worker that died)."""
        return self._executor is not None and self.ready_workers > 0

    def _worker_lost(self, executor: Executor, exc: BaseException) -> None:
        self.lost_tasks += 1
        if isinstance(exc, BrokenProcessPool):
            self._restart(executor)
            return
        log.error("a planner worker died (%s); pebble replaces it", exc)
        if self._ready is not None and executor is self._executor:
            with self._ready.get_lock():
                self._ready.value = max(int(self._ready.value) - 1, 0)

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
        """Run one task under a reservation, within ``opts.deadline``; never raises.

        A task whose worker dies is submitted once more (the planner is a pure function of
        the request); a second loss, or no time left for it, is a 503 ``worker-lost``."""
        timeout = time_budget_exceeded(opts.budget_s)
        for attempt in range(2):
            if not await res.acquire(opts.deadline - time.monotonic()):
                return Outcome.of_problem(timeout)
            if self._executor is None:
                self.start()
            executor = self._executor
            assert executor is not None
            try:
                fut = executor.submit(compute, kind, request, opts)
            except (BrokenProcessPool, RuntimeError) as exc:
                res.unused()
                self._restart(executor)
                if attempt == 0:
                    log.warning("submission failed (%s); retrying on the restarted pool", exc)
                    self.retried += 1
                    continue
                break
            res.submitted()
            fut.add_done_callback(self._on_loop(res.task_done))
            wrapped = asyncio.wrap_future(fut)
            try:
                # shield: a timeout must not cancel a running task (pebble would kill its
                # worker); it keeps its slot until it finishes, see the module docstring.
                return await asyncio.wait_for(
                    asyncio.shield(wrapped), max(opts.deadline - time.monotonic(), 0.0)
                )
            except TimeoutError:
                if not fut.running():
                    fut.cancel()  # still queued: removed, its slot comes back now
                return Outcome.of_problem(timeout)
            except LOST as exc:
                self._worker_lost(executor, exc)
                if attempt == 0:
                    self.retried += 1
                    log.warning("%s task lost with its worker; retrying once", kind)
        return Outcome.of_problem(worker_lost(self.retry_after_s), self.retry_after_s)
