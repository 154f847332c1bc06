"""Start-up: how long a fresh process takes to be ready to plan, and what it holds.

Every figure is a fresh Python process, as a service worker, the CLI or a new user meets it:

- cold cache (the baseline, measured in the same run): a worker's warm-up
  (``planner.api.warmup``: preview gains, the δ_DS table, the second stage's NLPs) with an
  empty ``STEPOVER_CACHE_DIR``, so that it compiles the node functions first;
- warm cache: the same warm-up once the cache holds them (median of ``--runs``);
- ``stepover plan`` of the paper's case, end to end (the CLI's own process, warm cache);
- a URDF robot the process has never seen (the packaged biped, in the request), planned
  right after the warm-up: its time and the second stage's build time;
- memory of a ready worker by part (resident set, MB): the imports, the node functions,
  the warm-up's NLPs, the first plan (Ipopt and MUMPS), five more plans;
- the same warm-up and first plan without a C compiler (``STEPOVER_COMPILER=none``).

Prints each figure, the ratio cold / warm, and last ``startup_s: X`` (the warm-cache
worker's ready time, median).

    python bench/startup.py [--runs N]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAPER = {
    "obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0},
    "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
}

# The child: warm up, plan, and report each part's resident memory. With "parts" it warms
# up step by step (what planner.api.warmup does, in its order) to weigh each part.
CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
def rss():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
task = json.loads(sys.argv[1])
out = {}
import numpy, scipy.linalg, casadi, planner, planner.api
from planner.chain.delta import check_feasibility
from planner.optimisation.kernels import kernels
from planner.robot.builtin import builtin_robots
out["imports_mb"] = rss()
if task.get("parts"):
    builtin_robots()
    out["robots_mb"] = rss()
    k = kernels()
    out["kernels_mb"] = rss()
    p = planner.api._problem(planner.api.parse_request({"obstacle": planner.api.WARMUP_OBSTACLE}))
    check_feasibility(p)
    out["tables_mb"] = rss()
    planner.api._warm_second_stage("hrp2")
else:
    k = kernels()
    planner.api.warmup()
out["note"] = k.note
out["ready_s"] = time.perf_counter() - t0
out["ready_mb"] = rss()
if task.get("plan"):
    t1 = time.perf_counter()
    doc = planner.plan(task["plan"]).document()
    out["plan_s"] = time.perf_counter() - t1
    out["plan_build_s"] = doc["second_stage"].get("build_time")
    out["plan_stage"] = doc["diagnostics"]["stage"]
    out["first_plan_mb"] = rss()
    for _ in range(task.get("more", 0)):
        planner.plan(task["plan"])
    out["more_plans_mb"] = rss()
print(json.dumps(out))
"""


def child(env: dict[str, str], task: dict) -> dict:
    t0 = time.perf_counter()
    run = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(task)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    )
    out = json.loads(run.stdout.strip().splitlines()[-1])
    out["process_s"] = time.perf_counter() - t0
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    biped = (ROOT / "planner" / "data" / "biped.urdf").read_text()
    legs = {
        s: {"hip": f"{s}_hip_pitch", "knee": f"{s}_knee", "ankle": f"{s}_ankle_pitch"}
        for s in ("left", "right")
    }
    urdf_request = {
        "obstacle": {"height": 0.02, "width": 0.20, "distance": 1.0},
        "robot": {"urdf": biped, "legs": legs, "name": "never-seen"},
    }
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "STEPOVER_CACHE_DIR": cache, "OMP_NUM_THREADS": "1"}
        cold = child(env, {})
        print(f"cold cache: ready in {cold['ready_s']:.2f} s ({cold['note']})")
        warm = [child(env, {"plan": PAPER}) for _ in range(args.runs)]
        ready = statistics.median(w["ready_s"] for w in warm)
        print(f"warm cache: ready in {ready:.2f} s (median of {args.runs}; {warm[0]['note']})")
        first = statistics.median(w["plan_s"] for w in warm)
        print(f"warm cache: the paper's case right after the warm-up: {first:.2f} s")
        print(f"ratio cold / warm: {cold['ready_s'] / ready:.1f}")
        request = Path(cache) / "paper.json"
        request.write_text(json.dumps(PAPER))
        cli = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            subprocess.run(
                [sys.executable, "-m", "app.cli", "plan", str(request)],
                env=env,
                check=True,
                capture_output=True,
                cwd=ROOT,
            )
            cli.append(time.perf_counter() - t0)
        print(f"stepover plan (paper's case, fresh process): {statistics.median(cli):.2f} s")
        import importlib.util

        urdf = importlib.util.find_spec("pinocchio") is not None  # the robots extra
        mem = child(env, {"plan": urdf_request if urdf else PAPER, "more": 5, "parts": True})
        if urdf:
            print(
                f"a URDF robot never seen: planned in {mem['plan_s']:.2f} s right after the "
                f"warm-up ({mem['plan_stage']}, second-stage build {mem['plan_build_s']} s)"
            )
        else:
            print("a URDF robot never seen: needs the robots extra (pinocchio); the paper's case")
        parts = (
            ("imports (numpy, scipy, casadi, the planner's modules)", mem["imports_mb"]),
            ("built-in robots (Talos from the cache)", mem["robots_mb"] - mem["imports_mb"]),
            ("node functions", mem["kernels_mb"] - mem["robots_mb"]),
            ("preview gains, δ_DS table", mem["tables_mb"] - mem["kernels_mb"]),
            ("NLPs (three phase structures, five solvers)", mem["ready_mb"] - mem["tables_mb"]),
            (
                "first plan (Ipopt, MUMPS; a URDF's pinocchio)",
                mem["first_plan_mb"] - mem["ready_mb"],
            ),
            ("five more plans", mem["more_plans_mb"] - mem["first_plan_mb"]),
        )
        for what, mb in parts:
            print(f"memory: {what}: {mb:+.0f} MB")
        print(f"memory: a ready worker after six plans: {mem['more_plans_mb']:.0f} MB")
        slow = child(
            {**env, "STEPOVER_COMPILER": "none", "STEPOVER_CACHE_DIR": cache + "/none"},
            {"plan": PAPER},
        )
        print(
            f"without a C compiler: ready in {slow['ready_s']:.2f} s, the paper's case in "
            f"{slow['plan_s']:.2f} s, {slow['plan_s'] / first:.1f}x the compiled ({slow['note']})"
        )
    print(f"startup_s: {ready:.2f}")


if __name__ == "__main__":
    main()
