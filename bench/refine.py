"""Benchmark of the refinement (planner.optimisation.refine: the second stage's problem run
on the returned plan); not a test.

For the paper's case (0.20 m high, 0.05 m wide, 3 cm margins, 1.0 m ahead) and a few grid
obstacles (analytic and optimised plans; 0.25 x 0.03 m, which the old refinement failed
on): the plan's time without refinement (the baseline), the refinement's status,
iterations and solve time (median of ``--repeat``), the ratio refined / plain plan time,
and the swing soles' apex over the boundary before and after. The solvers are built first
(as in a worker). The last line is ``solve_median_s: X`` for the paper's case.

Usage: python bench/refine.py [--repeat N] [--budget S]
"""

from __future__ import annotations

import argparse
import statistics
import time

import planner
import planner.api
from planner.errors import Problem

CASES = {
    "paper": (0.20, 0.05),
    "tall and thin": (0.25, 0.03),
    "low": (0.10, 0.05),
    "wide": (0.05, 0.20),
    "tall": (0.25, 0.10),
}


def request(h: float, w: float, budget: float | None = None) -> dict:
    req: dict = {
        "obstacle": {"height": h, "width": w, "distance": 1.0},
        "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
    }
    if budget is not None:
        req["refine"] = {"enabled": True, "max_wall_time": budget}
    return req


def apex(doc: dict) -> float:
    return max(doc["diagnostics"]["swing_sole_apex"].values(), default=0.0)


def timed(req: dict) -> tuple[float, dict]:
    t0 = time.perf_counter()
    doc = planner.plan(req).document()
    return time.perf_counter() - t0, doc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--budget", type=float, default=20.0)
    args = ap.parse_args()
    planner.api.warmup()
    paper_median = float("nan")
    for name, (h, w) in CASES.items():
        try:
            t_plain, plain = timed(request(h, w))
        except Problem as exc:
            print(f"{name} ({h} x {w}): refused: {exc.detail[:120]}")
            continue
        runs = [timed(request(h, w, args.budget)) for _ in range(max(1, args.repeat))]
        r = runs[-1][1]["refinement"]
        solve = statistics.median(d["refinement"]["solve_time"] for _, d in runs)
        t_ref = statistics.median(t for t, _ in runs)
        print(
            f"{name} ({h} x {w}): {plain['diagnostics']['stage']} plan {t_plain:.2f} s; "
            f"refinement {r['status']}, {r['iterations']} iterations, {r['rounds']} rounds, "
            f"solve {solve:.2f} s (median of {len(runs)}), refined plan {t_ref:.2f} s "
            f"({t_ref / t_plain:.2f}x the plain plan); soles {apex(plain):.3f} -> "
            f"{apex(runs[-1][1]):.3f} m over the boundary",
            flush=True,
        )
        if name == "paper":
            paper_median = solve
    print(f"solve_median_s: {paper_median:.3f}")


if __name__ == "__main__":
    main()
