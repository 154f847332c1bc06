"""Benchmark: how low bench/plan.py's ratio can go, whatever the foot planner costs.

bench/plan.py's goal is a whole plan cheaper than one textbook preview loop over the same
horizon (ratio < 1). This measures lower bounds of that ratio by *replaying* parts of the
paper's-case plan: a first plan records what a part returned, call by call, then timed
plans get the recorded answers back at no cost (the plan is deterministic, so the calls
come in the same order; every replayed plan is checked to be bit-identical to the real
one). What is left is what the rest of the chain costs:

1. ``kernels``: every leg IK (``leg_ik``) and leg-outline-against-box test
   (``leg_hits_box``) free: the best that compiled collision kernels could do.
2. ``crossings``: the whole foot planner between the preview loops (B2-B3 of Fig. 8:
   P1/P2 searches, polynomials, ΔZ_h, adapter; ``plan_crossings``) free: what feasibility,
   footholds, both preview loops, the multibody ZMP and the checks cost on their own.

Prints each median and its ratio to the textbook loop, measured in the same run; the LAST
line is ``floor_ratio: X``, the ratio with the foot planner free (2).

Run: ``python bench/floor.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import importlib
import statistics
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

import planner
from planner.chain.preview import gains_for, preview_loop

REQUEST = {
    "obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0},
    "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
}
# Where each replayed function is looked up at call time (``from ... import name``).
USERS = {
    "leg_ik": (
        "planner.chain.points",
        "planner.chain.swing",
        "planner.chain.adapter",
        "planner.chain.crossing",
        "planner.chain.motion",
        "planner.chain.feasibility",
    ),
    "leg_hits_box": (
        "planner.chain.points",
        "planner.chain.swing",
        "planner.chain.adapter",
        "planner.chain.feasibility",
    ),
    "plan_crossings": ("planner.pipeline.stages",),
}


class Replay:
    """Records a function's answers, then hands them back in the same order."""

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.fn, self.answers, self.next, self.recording = fn, [], 0, True

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if self.recording:
            out = self.fn(*args, **kwargs)
            self.answers.append(out)
            return out
        out = self.answers[self.next]
        self.next += 1
        return out


@contextmanager
def replayed(names: tuple[str, ...]) -> Iterator[list[Replay]]:
    saved, replays = [], []
    for name in names:
        mods = [importlib.import_module(m) for m in USERS[name]]
        rep = Replay(getattr(mods[0], name))
        replays.append(rep)
        for mod in mods:
            saved.append((mod, name, getattr(mod, name)))
            setattr(mod, name, rep)
    try:
        yield replays
    finally:
        for mod, name, fn in saved:
            setattr(mod, name, fn)


def timed_plans(repeat: int, replays: list[Replay], reference: Any) -> float:
    """Median plan time (ms); the first plan records (or is the warm-up)."""
    planner.plan(REQUEST)
    for r in replays:
        r.recording = False
    times = []
    for _ in range(repeat):
        for r in replays:
            r.next = 0
        t0 = time.perf_counter()
        plan = planner.plan(REQUEST)
        times.append((time.perf_counter() - t0) * 1e3)
        for r in replays:
            assert r.next == len(r.answers), "the replayed calls came in another order"
        assert np.array_equal(plan.mb_final.zmp, reference.mb_final.zmp), "replay changed the plan"
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed plans per variant")
    args = ap.parse_args()

    reference = planner.plan(REQUEST)
    full = timed_plans(args.repeat, [], reference)
    with replayed(("leg_ik", "leg_hits_box")) as reps:
        kernels = timed_plans(args.repeat, reps, reference)
        calls = {r.fn.__name__: len(r.answers) for r in reps}
    with replayed(("plan_crossings",)) as reps:
        crossings = timed_plans(args.repeat, reps, reference)

    gains = gains_for(reference.problem)
    preview_loop(gains, reference.zmp_ref)  # warm-up
    loop_ms = []
    for _ in range(5):
        t0 = time.perf_counter()
        preview_loop(gains, reference.zmp_ref)
        loop_ms.append((time.perf_counter() - t0) * 1e3)
    loop = statistics.median(loop_ms)

    print(f"textbook preview loop over the plan's {reference.t.size} samples: {loop:.1f} ms")
    print(f"whole plan:                              {full:7.1f} ms  ratio {full / loop:5.2f}")
    print(
        f"leg IK and box tests free ({calls['leg_ik']} + {calls['leg_hits_box']} calls): "
        f"{kernels:7.1f} ms  ratio {kernels / loop:5.2f}"
    )
    print(
        f"foot planner (plan_crossings) free:      {crossings:7.1f} ms  "
        f"ratio {crossings / loop:5.2f}"
    )
    print(f"floor_ratio: {crossings / loop:.2f}")


if __name__ == "__main__":
    main()
