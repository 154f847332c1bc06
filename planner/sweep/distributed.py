"""The atlas's sweep on Dask distributed (the ``sweep`` extra): a LocalCluster of worker
processes on this machine by default, or the cluster of a running scheduler.

One node is one task (:func:`planner.sweep.node.solve_node`); a worker process holds one
thread, so one solver (the second stage's Ipopt is single-threaded, and two solves in one
process would share its NLP cache's lock). Tasks are submitted in grid order and their
results come back to this process, which writes each node's file as it arrives
(planner.sweep.build.write_node, given as ``done``): the workers need no shared file system, and a
sweep that stops loses only the nodes in flight. A real cluster: on one machine
``dask scheduler`` (it prints its ``tcp://HOST:8786``), on each of the others
``dask worker tcp://HOST:8786 --nthreads 1 --nworkers N`` (stepover installed there, the
same version), then ``stepover atlas build --robot NAME --scheduler tcp://HOST:8786``.
"""

from __future__ import annotations

from collections.abc import Callable

from planner.memory.atlas import Node
from planner.sweep.node import NodeSpec, solve_node

# Each worker process's environment: one BLAS thread (as the service's workers and the
# tests), so that a node's numbers do not depend on how many cores the worker has.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def _task(i: int, j: int, spec: NodeSpec) -> tuple[int, int, Node]:
    return i, j, solve_node(spec)


def sweep_dask(
    todo: list[tuple[int, int, NodeSpec]],
    done: Callable[[int, int, Node], None],
    tick: Callable[[int, int], None],
    total: int,
    workers: int,
    scheduler: str | None,
    tag: str = "",
) -> None:
    """Plan ``todo`` (grid indices and specs) on a Dask cluster; ``done`` gets each node
    as it arrives (it writes the node's file), then ``tick`` the count of nodes done of
    ``total``. ``tag``: names the tasks (the build's digest)."""
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - the extra is missing
        raise RuntimeError(
            "the atlas's sweep on Dask needs the sweep extra: pip install 'stepover[sweep]'"
        ) from exc
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            env=WORKER_ENV,
        )
    count = total - len(todo)
    try:
        with Client(scheduler or cluster) as client:
            futures = [
                client.submit(_task, i, j, spec, key=f"stepover-node-{i}-{j}-{tag}")
                for i, j, spec in todo
            ]
            for fut in as_completed(futures):
                i, j, node = fut.result()
                done(i, j, node)
                count += 1
                tick(count, total)
    finally:
        if cluster is not None:
            cluster.close()
