"""The atlas's sweep from 1 to 2 workers (issue 28): 24 nodes of HRP-2's grid (boundary
tops 0.16-0.26 m, widths 0.08-0.14 m: nodes the second stage makes executable, the
sweep's typical cost), each build in a fresh directory. Baseline measured in the same run:
the nodes in this process, one after the other. Then a Dask LocalCluster of 1 and of 2
worker processes (their start and warm-up included). Prints each wall time, the per-node
cost and the speed-ups; last line ``sweep_speedup_2_workers: X`` (the 1-worker cluster's
time over the 2-worker one's, their start included).

    python bench/sweep.py      (about 3 min on 2 cores)
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

# bench/http.py would shadow the standard library's http for Dask's imports (the script's
# directory comes first on sys.path)
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import planner.api  # noqa: E402
from planner.sweep.build import Grid, build_atlas, build_for  # noqa: E402

GRID = Grid((0.16, 0.18, 0.2, 0.22, 0.24, 0.26), (0.08, 0.1, 0.12, 0.14))


def timed(workers: int, distributed: bool) -> tuple[float, bytes]:
    with tempfile.TemporaryDirectory() as d:
        build = build_for("hrp2", GRID, Path(d) / "nodes")
        t0 = time.perf_counter()
        _, path, _, _ = build_atlas(build, Path(d) / "a.npz", workers, None, None, distributed)
        return time.perf_counter() - t0, path.read_bytes()


def main() -> None:
    planner.api.warmup()
    n = len(GRID.heights) * len(GRID.widths)
    serial, a = timed(1, False)
    print(f"serial, in this process: {serial:.1f} s ({serial / n:.2f} s a node)", flush=True)
    one, b = timed(1, True)
    print(f"Dask LocalCluster, 1 worker: {one:.1f} s ({serial / one:.2f}x)", flush=True)
    two, c = timed(2, True)
    print(f"Dask LocalCluster, 2 workers: {two:.1f} s ({serial / two:.2f}x)", flush=True)
    print(f"from 1 to 2 Dask workers: {one / two:.2f}x ({one / n:.2f} and {two / n:.2f} s a node)")
    print(f"the same atlas each way: {a == b == c}")
    print(f"sweep_speedup_2_workers: {one / two:.2f}")


if __name__ == "__main__":
    main()
