"""Benchmark: the whole step-over plan against one textbook preview loop.

The plan of the paper's case (obstacle 0.20 m high, 0.05 m wide, 1.0 m ahead, 3 cm margins;
Verrelst et al. Fig. 3) through ``planner.plan``, median of a few runs after one warm-up
(the warm-up fills the per-process caches: preview gains, the δ_DS table). In the same
process, the textbook per-sample preview servo ``planner.chain.preview.preview_loop`` over the
same horizon (the plan's ``zmp_ref``, one value per sample of its ``t``) with the plan's
gains: one cart-table preview of the plan's length, the unit a step-over plan is measured
against. Prints both medians, where the plan's time goes (``diagnostics.timings_ms``,
median per stage over the timed runs), and as the LAST line ``ratio: X`` (plan median
divided by loop median, two decimals). The goal is a ratio below 1.

Run: ``python bench/plan.py [--repeat N] [--loop-repeat M]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import planner
from planner.chain.preview import gains_for, preview_loop

REQUEST = {
    "obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0},
    "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="timed plans (each takes seconds)")
    ap.add_argument("--loop-repeat", type=int, default=5, help="timed preview loops")
    args = ap.parse_args()

    plan = planner.plan(REQUEST)  # warm-up
    plan_ms, stages = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        plan = planner.plan(REQUEST)
        plan_ms.append((time.perf_counter() - t0) * 1e3)
        stages.append(plan.diagnostics["timings_ms"])

    gains = gains_for(plan.problem)
    zref = plan.zmp_ref
    preview_loop(gains, zref)  # warm-up
    loop_ms = []
    for _ in range(args.loop_repeat):
        t0 = time.perf_counter()
        preview_loop(gains, zref)
        loop_ms.append((time.perf_counter() - t0) * 1e3)

    t_plan, t_loop = statistics.median(plan_ms), statistics.median(loop_ms)
    n = len(plan.t)
    T = plan.problem.sample_time
    d = plan.diagnostics
    ob = REQUEST["obstacle"]
    print(f"case: obstacle {ob}, margins 0.03 m; {n} samples ({n * T:.2f} s at {T * 1e3:g} ms)")
    f = plan.feasibility
    print(
        f"plan: step {f.step_length:.4f} m, hip {f.hip_height:.4f} m, "
        f"max ZMP error {d['max_zmp_error'] * 1e3:.1f} mm (first loop "
        f"{d['max_zmp_error_first_loop'] * 1e3:.1f} mm), min clearance {d['min_clearance']:.4f} m"
    )
    print(f"plan() runs (ms): {', '.join(f'{v:.0f}' for v in plan_ms)}")
    print(f"plan() median: {t_plan:.1f} ms")
    print(f"preview_loop() over the plan's horizon (NL = {gains.NL}), median: {t_loop:.1f} ms")
    print("where the plan's time goes (median ms per stage, diagnostics.timings_ms):")
    names = [k for k in stages[0] if all(k in s for s in stages)]
    for k in names:
        v = statistics.median(s[k] for s in stages)
        share = f"  {100 * v / t_plan:5.1f} %" if k not in ("total", "total_with_retries") else ""
        print(f"  {k:<24} {v:10.1f}{share}")
    print(f"ratio: {t_plan / t_loop:.2f}")


if __name__ == "__main__":
    main()
