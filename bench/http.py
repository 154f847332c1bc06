"""HTTP overhead and throughput of the service, measured through a real server (not a test).

    python bench/http.py [--requests 30] [--duration 10] [--workers N]

1. Latency: p50/p99 of sequential ``POST /v1/plan`` (paper's case) through a server started
   here (uvicorn subprocess on a free 127.0.0.1 port, the production process pool), and the
   median of ``planner.api.plan`` for the same request in this process, the two interleaved
   so that both see the same machine load.
2. Throughput at concurrency 4 and 16 for ``--duration`` seconds each: plans per second and
   the counts of 200s, 503s and other answers (a client waits Retry-After after a 503).

The last line is ``ratio: X`` = HTTP p50 / in-process median (goal: at most 1.5). The load
generator runs on the same machine, so at high concurrency it competes with the workers.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import time
from collections import Counter
from pathlib import Path

# `python bench/http.py` puts bench/ first on sys.path, where this file would shadow the
# standard library's `http` package that httpx imports; put the checkout there instead.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parent))

import httpx  # noqa: E402

from app.localserver import LocalServer  # noqa: E402

PAPER = {"obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0}}


def percentile(values: list[float], q: float) -> float:
    s = sorted(values)
    k = min(len(s) - 1, max(0, round(q / 100 * (len(s) - 1))))
    return s[k]


def latencies(url: str, n: int) -> tuple[list[float], list[float], int]:
    """In-process and HTTP times, interleaved so that both see the same machine load."""
    import planner.api

    if hasattr(planner.api, "warmup"):
        planner.api.warmup()  # what the workers do (without the refinement solver)
    planner.api.plan(PAPER).document()  # the first call fills per-process caches
    local, http = [], []
    size = 0
    with httpx.Client(base_url=url, timeout=120.0) as c:
        for _ in range(3):  # a first request for every worker
            c.post("/v1/plan", json=PAPER).raise_for_status()
        for _ in range(n):
            t0 = time.perf_counter()
            planner.api.plan(PAPER).document()
            local.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            r = c.post("/v1/plan", json=PAPER)
            http.append(time.perf_counter() - t0)
            r.raise_for_status()
            size = len(r.content)
    return local, http, size


async def load(url: str, concurrency: int, duration: float) -> tuple[Counter[str], float]:
    counts: Counter[str] = Counter()
    end = time.perf_counter() + duration
    limits = httpx.Limits(max_connections=concurrency)
    async with httpx.AsyncClient(base_url=url, timeout=120.0, limits=limits) as c:

        async def client() -> None:
            while time.perf_counter() < end:
                retry_after = 0.0
                try:
                    r = await c.post("/v1/plan", json=PAPER)
                    key = str(r.status_code) if r.status_code in (200, 503, 504) else "other"
                    retry_after = float(r.headers.get("retry-after", 0))
                except httpx.HTTPError:
                    key = "network error"
                counts[key] += 1
                if key == "503":
                    await asyncio.sleep(retry_after)  # what a polite client does

        t0 = time.perf_counter()
        await asyncio.gather(*(client() for _ in range(concurrency)))
        elapsed = time.perf_counter() - t0
    return counts, elapsed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=30, help="sequential requests (latency)")
    ap.add_argument("--duration", type=float, default=10.0, help="seconds per load level")
    ap.add_argument("--workers", type=int, default=None, help="pool size (default: CPUs)")
    ap.add_argument("--concurrency", type=int, nargs="+", default=[4, 16])
    args = ap.parse_args()

    # The benchmark plans without refinement: skip building its solver in the workers.
    with LocalServer({"STEPOVER_WARM_REFINE": "false"}, workers=args.workers) as server:
        ready = httpx.get(server.url + "/readyz").json()
        print(f"server: {ready['workers']} workers, capacity {ready['capacity']}")
        local, http, size = latencies(server.url, args.requests)
        local_median = statistics.median(local)
        p50 = percentile(http, 50)
        print(
            f"in-process planner.plan: median {local_median * 1e3:.1f} ms, "
            f"p99 {percentile(local, 99) * 1e3:.1f} ms (n={len(local)})"
        )
        print(
            f"HTTP POST /v1/plan: p50 {p50 * 1e3:.1f} ms, p99 {percentile(http, 99) * 1e3:.1f} "
            f"ms (n={len(http)}, {size / 1e6:.2f} MB per response)"
        )
        for conc in args.concurrency:
            counts, elapsed = asyncio.run(load(server.url, conc, args.duration))
            others = {k: v for k, v in counts.items() if k not in ("200", "503")}
            detail = ", ".join(f"{k}: {v}" for k, v in sorted(others.items())) or "none"
            print(
                f"concurrency {conc:>2}: {counts['200'] / elapsed:.2f} plans/s over "
                f"{elapsed:.1f} s; 200: {counts['200']}, 503: {counts['503']}, "
                f"other: {sum(others.values())} ({detail})"
            )
    print(f"ratio: {p50 / local_median:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
