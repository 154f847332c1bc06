"""Benchmark of the step-over refinement (planner.refine); not a test.

For the paper's case (0.20 m high, 0.05 m wide, 3 cm margins, 1.0 m ahead), two larger
obstacles (the analytic planner refuses them today: they are reported as refused) and
smaller ones it accepts: the analytic plan's time, the solver build time (first
refinement in the process), the solve times of later refinements (median of
``--repeat``), Ipopt's iterations and status, the ratio solve / analytic plan time, the
before/after margins and, for a plan returned unrefined, the reason.
The last line is ``solve_median_s: X`` for the paper's case.

Usage: python bench/refine.py [--repeat N] [--budget S]
"""

from __future__ import annotations

import argparse
import statistics
import time

import planner
from planner.errors import Problem
from planner.refine import refine_plan

# The paper's case, two larger obstacles (refused by the analytic planner at the time of
# writing: 0.21 m high, the swing cannot clear the boundary; 0.06 m wide, the trailing
# leg cannot reach), and smaller ones that it accepts.
CASES = {
    "paper": (0.20, 0.05),
    "higher": (0.21, 0.05),
    "wider": (0.20, 0.06),
    "narrow": (0.18, 0.02),
    "lower": (0.15, 0.05),
    "low": (0.12, 0.05),
    "lowest": (0.10, 0.05),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--budget", type=float, default=30.0)
    args = ap.parse_args()
    paper_median = float("nan")
    for name, (h, w) in CASES.items():
        t0 = time.perf_counter()
        try:
            plan = planner.plan({"obstacle": {"height": h, "width": w, "distance": 1.0}})
        except Problem as exc:
            print(f"{name} ({h} x {w}): analytic planner refuses it: {exc.detail}")
            continue
        t_plan = time.perf_counter() - t0
        first = refine_plan(plan, args.budget)
        r = first.refinement
        print(
            f"{name} ({h} x {w}): analytic plan {t_plan:.2f} s; build {r['build_time']:.2f} s; "
            f"first solve {r['solve_time']:.2f} s, {r['iterations']} iterations, "
            f"{r['status']} ({r.get('ipopt_status')}); grid {r['grid']}"
        )
        solves, iters = [], []
        for _ in range(args.repeat):
            again = refine_plan(plan, args.budget).refinement
            solves.append(again["solve_time"])
            iters.append(again["iterations"])
        med = statistics.median(solves)
        print(
            f"  later solves {[round(s, 3) for s in solves]} s (median {med:.3f} s), "
            f"iterations {iters}, solve / analytic plan time {med / t_plan:.2f}"
        )
        print(f"  before {r['before']}")
        print(f"  after  {r['after']}")
        if "reason" in r:
            print(f"  returned unrefined: {r['reason']}")
        if name == "paper":
            paper_median = med
    print(f"solve_median_s: {paper_median:.3f}")


if __name__ == "__main__":
    main()
