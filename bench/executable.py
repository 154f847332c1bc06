"""The paper's case end to end with the default limits: the analytic chain, then the
second stage that makes the motion executable (planner.optimisation).

Baseline measured in the same run: the chain alone (``limits: report``) on the same
request. The solver is built once per process (as in a service worker) before the timed
runs. Prints, per run, the second stage's iterations and solve time; then the medians,
the ratio to the chain alone, the problem size and the time per Ipopt iteration; last
line ``executable_p50_s: X``.

    python bench/executable.py [--runs N] [--swings low|chain] [--plane 3d|sagittal]

``--swings low`` (or ``chain``) times the request with that ``swings`` instead; the last
line is then ``executable_low_p50_s: X`` (``executable_chain_p50_s: X``). ``--plane 3d``
plans in 3-D (the lateral loops, the 3-D legs and their checks; the chain alone too), last
line ``executable_3d_p50_s: X``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import planner
import planner.api

PAPER = {
    "obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0},
    "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--swings", choices=("auto", "low", "chain"), default="auto")
    ap.add_argument("--plane", choices=("3d", "sagittal"), help="the request's plane")
    args = ap.parse_args()
    base = {**PAPER, "plane": args.plane} if args.plane else PAPER
    request = {**base, "swings": args.swings}
    planner.api.warmup()  # preview gains, δ_DS table, the second stage's solvers
    chain, total, iters, solve = [], [], [], []
    for i in range(args.runs):
        t0 = time.perf_counter()
        planner.plan({**base, "limits": "report"})
        chain.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        plan = planner.plan(request)
        total.append(time.perf_counter() - t0)
        s = plan.second
        iters.append(s["iterations"])
        solve.append(s["solve_time"])
        print(
            f"run {i}: chain {chain[-1]:.3f} s, end to end {total[-1]:.3f} s, second stage "
            f"{s['status']} in {s['iterations']} iterations, {s['solve_time']:.3f} s"
        )
    from planner.chain.delta import check_feasibility
    from planner.chain.footholds import gait_for
    from planner.optimisation.grid import ExecOptions
    from planner.optimisation.nlp import formulation_for

    problem = planner.api._problem(planner.api.parse_request(PAPER))
    form, _ = formulation_for(gait_for(problem, check_feasibility(problem)), 0.005, ExecOptions())
    p50 = statistics.median(total)
    print(f"chain alone (baseline) median: {statistics.median(chain):.3f} s")
    print(f"ratio end to end / chain alone: {p50 / statistics.median(chain):.1f}")
    size = f"{form.n_x} variables, {form.n_g} constraints"
    print(f"problem: {size}, built in {form.build_time:.2f} s")
    print(
        f"second stage median: {statistics.median(solve):.3f} s, "
        f"{statistics.median(iters)} iterations, "
        f"{1000 * sum(solve) / max(1, sum(iters)):.0f} ms per iteration"
    )
    name = "executable_p50_s" if args.swings == "auto" else f"executable_{args.swings}_p50_s"
    if args.plane == "3d":
        name = name.replace("executable", "executable_3d")
    print(f"{name}: {p50:.3f}")


if __name__ == "__main__":
    main()
