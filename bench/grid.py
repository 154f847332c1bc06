"""The 7 x 5 grid of docs/performance.md: heights and widths 0.02-0.30 m, 1.0 m ahead, 3 cm
margins, HRP-2 (or ``--robot``), each obstacle planned twice: the chain alone
(``limits: report``, the baseline, counted executable when its plan keeps every range,
speed and torque limit) and the default request (the second stage where needed). Prints
one line per obstacle (outcome, stage, Ipopt iterations, rounds and start, the crossing
steps' time where the planner chose it, the swing soles' highest point over the safety
boundary, seconds, or the refusal), then both counts;
last line ``grid_executable: N``. The solver is built once first (as in a worker).
``--refine``: the default request with the refinement too (20 s), its outcome per line and
how many of the executable plans it solved.

    python bench/grid.py [--reverse] [--swings low|chain] [--robot talos] [--refine]
                         [--plane 3d|sagittal] [--no-atlas]
    (HRP-2: about 5 min on an idle 2-core machine; Talos: about 10)
"""

from __future__ import annotations

import argparse
import time

import planner
import planner.api
from planner.errors import Problem

HEIGHTS = (0.02, 0.05, 0.10, 0.15, 0.20, 0.25, 0.30)
WIDTHS = (0.02, 0.05, 0.10, 0.20, 0.30)


def within_limits(doc: dict) -> bool:
    d = doc["diagnostics"]
    peaks = d["joint_peaks"].values()
    return (
        not any(d["joint_limit_excess"].values())
        and max(p["speed_ratio"] for p in peaks) <= 1.0
        and max(p["torque_ratio"] for p in peaks) <= 1.0
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--reverse", action="store_true", help="the grid in reverse order")
    ap.add_argument(
        "--swings", choices=("auto", "low", "chain"), default="auto", help="request's swings"
    )
    ap.add_argument("--robot", default="hrp2", help="a built-in robot (default hrp2)")
    ap.add_argument("--refine", action="store_true", help="the refinement on every plan")
    ap.add_argument("--plane", choices=("3d", "sagittal"), help="the request's plane")
    ap.add_argument("--no-atlas", action="store_true", help="atlas: false (no warm starts)")
    args = ap.parse_args()
    planner.api.warmup()
    cases = [(h, w) for h in HEIGHTS for w in WIDTHS]
    if args.reverse:
        cases.reverse()
    chain_ok = done = refined = 0
    for h, w in cases:
        req = {
            "obstacle": {"height": h, "width": w, "distance": 1.0},
            "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
            "swings": args.swings,
            "robot": args.robot,
        }
        if args.plane:
            req["plane"] = args.plane
        if args.no_atlas:
            req["atlas"] = False
        if args.refine:
            req["refine"] = {"enabled": True, "max_wall_time": 20.0}
        try:
            chain = {k: v for k, v in req.items() if k != "refine"}
            chain_ok += within_limits(planner.plan({**chain, "limits": "report"}).document())
        except Problem:
            pass
        t0 = time.perf_counter()
        try:
            doc = planner.plan(req).document()
            s = doc["second_stage"]
            what = f"executable, {doc['diagnostics']['stage']}"
            if s["status"] != "not_needed":
                what += f" ({s['iterations']} iterations, {s['rounds']} rounds, {s['warm_start']})"
            over = doc["step_over"]["over_single"]
            if over != doc["request"]["gait"]["step_times"]["over_single"]:
                what += f", crossing steps at {over:g} s"
            apex = doc["diagnostics"]["swing_sole_apex"].values()
            what += f", soles up to {max(apex, default=0.0):.2f} m over the boundary"
            if args.refine:
                r = doc["refinement"]
                what += f"; refinement {r['status']} ({r.get('iterations')} iterations)"
                refined += r["status"] == "solved" and within_limits(doc)
            done += 1
        except Problem as exc:
            what = f"refused: {exc.detail[:150]}"
        print(f"{h:.2f} x {w:.2f} m: {what}, {time.perf_counter() - t0:.2f} s", flush=True)
    print(f"chain alone (baseline): {chain_ok} of {len(cases)} within every limit")
    print(f"default: {done} of {len(cases)} executable")
    if args.refine:
        print(f"refinement: solved on {refined} of the {done}, every limit kept")
    print(f"grid_executable: {done}")


if __name__ == "__main__":
    main()
