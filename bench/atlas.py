"""The atlas's warm starts against today's starts (issue 28), HRP-2, 3-D, on 2 cores.

50 random obstacles inside HRP-2's envelope (heights and widths drawn between its atlas's
nodes, never on one; 0.9-1.4 m ahead; 3 cm margins; seed 28), each planned twice: with
``atlas: false`` (the baseline, measured in the same run: the chain, then its second
stages) and by default (the atlas's warm start where its cell has one). Then the paper's
case end to end, 5 times each way. Prints one line per obstacle, then the figures: the
paper's case, the median and largest time of the obstacles the baseline needed the second
stage for, their median Ipopt iterations, and every obstacle the baseline made
executable and the atlas refused (there must be none). ``--grid``: the 7 x 5 grid of
bench/grid.py instead of the random obstacles, compared line for line. Last line
``atlas_warm_p50_s: X`` (the second-stage obstacles' median with the atlas).

    python bench/atlas.py [--n 50] [--grid]      (about 3 min; --grid about 8)
"""

from __future__ import annotations

import argparse
import random
import statistics
import time

import planner
import planner.api
from planner.errors import Problem
from planner.memory.envelope import envelope
from planner.memory.store import builtin_atlas

MARGINS = {"horizontal": 0.03, "vertical": 0.03}
PAPER = {"obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0}, "safety_margin": MARGINS}
HEIGHTS = (0.02, 0.05, 0.10, 0.15, 0.20, 0.25, 0.30)
WIDTHS = (0.02, 0.05, 0.10, 0.20, 0.30)


def timed(req: dict) -> tuple[float, dict | None, str]:
    t0 = time.perf_counter()
    try:
        plan = planner.plan(req)
    except Problem as exc:
        return time.perf_counter() - t0, None, exc.detail
    return time.perf_counter() - t0, plan.second, plan.diagnostics["stage"]


def random_obstacles(n: int, seed: int) -> list[tuple[float, float, float]]:
    """Obstacles inside the envelope: a width between two columns, a height below the
    lower of their largest executable heights, off every node by at least 2 mm."""
    env = envelope(builtin_atlas("hrp2"), MARGINS["horizontal"], MARGINS["vertical"])
    cols = [c for c in env.columns if c.max_height is not None]
    nodes_h = sorted({c.height for c in env.cells})
    rng = random.Random(seed)
    out: list[tuple[float, float, float]] = []
    while len(out) < n:
        k = rng.randrange(len(cols) - 1)
        a, b = cols[k], cols[k + 1]
        top = min(a.max_height, b.max_height)  # type: ignore[type-var]
        w = round(rng.uniform(a.width, b.width), 3)
        h = round(rng.uniform(0.02, top), 3)
        if min(abs(w - a.width), abs(w - b.width)) < 0.002:
            continue
        if min(abs(h - v) for v in nodes_h) < 0.002:
            continue
        out.append((h, w, round(rng.uniform(0.9, 1.4), 2)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--seed", type=int, default=28)
    ap.add_argument("--grid", action="store_true", help="bench/grid.py's 7 x 5 grid instead")
    args = ap.parse_args()
    planner.api.warmup()
    planner.plan(PAPER)  # the atlas read, the solvers warm
    if args.grid:
        cases = [(h, w, 1.0) for h in HEIGHTS for w in WIDTHS]
    else:
        cases = random_obstacles(args.n, args.seed)
    warm_t, warm_it, base_t, lost, gained, rows = [], [], [], [], [], []
    for h, w, d in cases:
        req = {"obstacle": {"height": h, "width": w, "distance": d}, "safety_margin": MARGINS}
        tb, sb, what_b = timed({**req, "atlas": False})
        ta, sa, what_a = timed(req)
        if sb is not None and sa is None:
            lost.append((h, w, d))
        if sb is None and sa is not None:
            gained.append((h, w, d))
        second = sb is not None and sb["status"] != "not_needed"
        if second:
            base_t.append(tb)
            warm_t.append(ta)
            if sa is not None:
                warm_it.append(sa.get("iterations") or 0)

        def say(s: dict | None, what: str, t: float) -> str:
            if s is None:
                return f"refused ({what[:60]}) {t:.2f} s"
            if s["status"] == "not_needed":
                return f"chain alone {t:.2f} s"
            return f"{s['warm_start']} {s['iterations']} it {t:.2f} s"

        rows.append(second)
        print(
            f"{h:.3f} x {w:.3f} m at {d:.2f} m: baseline {say(sb, what_b, tb)}; "
            f"atlas {say(sa, what_a, ta)}",
            flush=True,
        )
    paper_a = [timed(PAPER)[0] for _ in range(5)]
    paper_b = [timed({**PAPER, "atlas": False})[0] for _ in range(5)]
    pa, pb = statistics.median(paper_a), statistics.median(paper_b)
    print(f"paper's case end to end: atlas {pa:.3f} s, baseline {pb:.3f} s ({pb / pa:.1f}x)")
    if warm_t:
        mw, mb = statistics.median(warm_t), statistics.median(base_t)
        print(
            f"second-stage obstacles ({len(warm_t)} of {len(cases)}): atlas median {mw:.3f} s, "
            f"largest {max(warm_t):.3f} s; baseline median {mb:.3f} s, largest "
            f"{max(base_t):.3f} s ({mb / mw:.1f}x)"
        )
        if warm_it:
            print(
                f"Ipopt iterations with the atlas: median {statistics.median(warm_it):g}, "
                f"largest {max(warm_it)}"
            )
    print(f"executable without the atlas and refused with it: {len(lost)} {lost}")
    print(f"refused without the atlas and executable with it: {len(gained)} {gained}")
    print(f"atlas_warm_p50_s: {statistics.median(warm_t) if warm_t else float('nan'):.3f}")


if __name__ == "__main__":
    main()
