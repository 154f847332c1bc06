"""The step-over envelope of the built-in robots on the 7 x 5 grid (docs/robots.md).

    python scripts/robot_envelope.py [--robots hrp2,talos] [-o docs/img/envelope.png]

Heights 0.02-0.30 m x widths 0.02-0.30 m at 1.0 m, 3 cm margins, right leg first (the grid
of tests/test_properties.py). Each cell is planned with ``planner.plan``: a plan, or the
refusal's reason (straddle: the double-support check of §IV.A; chain: a later stage). Prints
one markdown table per robot and draws the figure.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

import planner  # noqa: E402
from planner.errors import Problem  # noqa: E402

HEIGHTS = (0.02, 0.05, 0.10, 0.15, 0.20, 0.25, 0.30)
WIDTHS = (0.02, 0.05, 0.10, 0.20, 0.30)


def cell(robot: str, h: float, w: float) -> tuple[str, str]:
    req = {
        "obstacle": {"height": h, "width": w, "distance": 1.0},
        "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
        "robot": robot,
    }
    try:
        doc = planner.plan(req).document()
    except Problem as exc:
        kind = "straddle" if "straddle" in exc.detail or "leg length" in exc.detail else "chain"
        return kind, exc.detail
    excess = doc["diagnostics"]["joint_limit_excess"]["hip"]
    return ("planned" if excess <= 0 else "planned, hip past range"), f"hip excess {excess:.3f}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="hrp2,talos")
    ap.add_argument("-o", "--output", default=str(ROOT / "docs" / "img" / "envelope.png"))
    args = ap.parse_args()
    robots = args.robots.split(",")
    grid = {r: {(h, w): cell(r, h, w) for h in HEIGHTS for w in WIDTHS} for r in robots}
    mark = {"planned": "P", "planned, hip past range": "p", "straddle": "s", "chain": "c"}
    for r in robots:
        print(f"\n{r}: P planned, p planned with the hip past its range (reported), "
              "s refused by the straddle, c refused later in the chain")  # fmt: skip
        print("| height \\ width | " + " | ".join(f"{w:.2f}" for w in WIDTHS) + " |")
        print("|---" * (len(WIDTHS) + 1) + "|")
        for h in HEIGHTS:
            print(f"| {h:.2f} | " + " | ".join(mark[grid[r][h, w][0]] for w in WIDTHS) + " |")
        for (h, w), (kind, why) in grid[r].items():
            if kind == "chain":
                print(f"  {h:.2f} x {w:.2f}: {why}")
    _figure(grid, args.output)
    planned = {r: sum(k.startswith("planned") for k, _ in grid[r].values()) for r in robots}
    print(" ".join(f"{r}_planned: {n}/{len(HEIGHTS) * len(WIDTHS)}" for r, n in planned.items()))
    return 0


def _figure(grid: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    colours = {"planned": "#2e7d32", "planned, hip past range": "#9ccc65",
               "straddle": "#c62828", "chain": "#ef9a9a"}  # fmt: skip
    fig, axes = plt.subplots(1, len(grid), figsize=(4.2 * len(grid), 4.2), squeeze=False)
    for ax, (robot, cells) in zip(axes[0], grid.items(), strict=True):
        for i, w in enumerate(WIDTHS):
            for j, h in enumerate(HEIGHTS):
                ax.add_patch(plt.Rectangle((i, j), 0.94, 0.94, color=colours[cells[h, w][0]]))
        ax.set_xlim(0, len(WIDTHS))
        ax.set_ylim(0, len(HEIGHTS))
        ax.set_xticks([i + 0.47 for i in range(len(WIDTHS))], [f"{w:.2f}" for w in WIDTHS])
        ax.set_yticks([j + 0.47 for j in range(len(HEIGHTS))], [f"{h:.2f}" for h in HEIGHTS])
        ax.set_xlabel("obstacle width (m)")
        ax.set_ylabel("obstacle height (m)")
        ax.set_title(f"{robot}: 1.0 m ahead, 3 cm margins")
        ax.set_aspect("equal")
    fig.legend(
        handles=[Patch(color=c, label=k) for k, c in colours.items()],
        loc="lower center",
        ncol=4,
        fontsize="small",
    )
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=90)


if __name__ == "__main__":
    sys.exit(main())
