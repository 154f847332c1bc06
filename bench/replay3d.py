"""The paper's plan in 3-D replayed open loop in MuJoCo (tests/replay3d.py; issue 27): with
its lateral sway, and the same plan with the sway removed (the baseline, in the same run).

Prints, for each: when the trunk's roll passes 10 deg (a fall), the largest trunk roll and
stance-sole tilt, and the contact centre of pressure against the planned ZMP in x and y
(median and 95th percentile, single and double support); then the ratio of the lateral
median error without the sway to that with it. Draws both in ``docs/img/replay3d.png``
(``--figure PATH`` elsewhere). Last line ``replay3d_cop_error_y_m: X`` (the median lateral
error with the sway). Needs the dev extra (mujoco, matplotlib).

    python bench/replay3d.py [--figure docs/img/replay3d.png]
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

import planner

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests"))
from replay3d import plan_motion, replay

REQUEST = {
    "obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0},
    "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
    "plane": "3d",
}


def _summary(name: str, p, r, planned: np.ndarray) -> float:
    m = p.final
    bad = np.flatnonzero(np.abs(r.trunk_roll) > np.radians(10.0))
    fall = f"falls at {r.t[bad[0]]:.2f} s" if bad.size else "stays up"
    tilt = max(
        float(np.degrees(r.sole_tilt[s][m.foot(s).support]).max()) for s in ("left", "right")
    )
    print(
        f"{name}: {fall}; trunk roll up to {np.degrees(np.abs(r.trunk_roll)).max():.2f} deg, "
        f"stance soles tilted up to {tilt:.2f} deg"
    )
    ok = ~np.isnan(r.cop[:, 0])
    both = m.foot("left").support & m.foot("right").support
    for phase, k in (("all", ok), ("single", ok & ~both), ("double", ok & both)):
        e = np.abs(r.cop[k] - planned[k])
        med, p95 = np.median(e, axis=0), np.percentile(e, 95, axis=0)
        print(
            f"  CoP - planned ZMP, {phase}: x median {med[0] * 1e3:.1f} mm, p95 "
            f"{p95[0] * 1e3:.1f}; y median {med[1] * 1e3:.1f} mm, p95 {p95[1] * 1e3:.1f}"
        )
    return float(np.median(np.abs(r.cop[ok, 1] - planned[ok, 1])))


def _figure(path: pathlib.Path, p, runs: dict, planned: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    t = p.t
    down = {}  # each run's samples until 0.3 s after its fall (lying, it says nothing)
    for name, r in runs.items():
        bad = np.flatnonzero(np.abs(r.trunk_roll) > np.radians(10.0))
        down[name] = t <= (t[bad[0]] + 0.3 if bad.size else np.inf)
    for i, (ax, label) in enumerate(zip(axes[:2], ("x", "y"), strict=True)):
        ax.plot(t, planned[:, i], "k", lw=1.5, label="planned ZMP")
        for (name, r), colour in zip(runs.items(), ("tab:blue", "tab:red"), strict=True):
            k = down[name]
            ax.plot(t[k], r.cop[k, i], colour, lw=0.8, alpha=0.8, label=f"CoP, {name}")
        ax.set_ylabel(f"{label} (m)")
        ax.legend(loc="upper left", fontsize=8)
    axes[1].set_ylim(-0.3, 0.3)
    for (name, r), colour in zip(runs.items(), ("tab:blue", "tab:red"), strict=True):
        k = down[name]
        axes[2].plot(t[k], np.degrees(r.trunk_roll[k]), colour, label=name)
    axes[2].set_ylim(-15, 15)
    axes[2].set_ylabel("trunk roll (deg)")
    axes[2].set_xlabel("t (s)")
    axes[2].legend(loc="upper left", fontsize=8)
    axes[0].set_title("The paper's plan in 3-D replayed open loop in MuJoCo")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    default = pathlib.Path(__file__).resolve().parents[1] / "docs" / "img" / "replay3d.png"
    ap.add_argument("--figure", type=pathlib.Path, default=default)
    args = ap.parse_args()
    p = planner.plan(REQUEST)
    planned = np.stack([p.mb_final.zmp, p.lateral.zmp], axis=1)
    runs, errors = {}, {}
    for name, sway in (("with its sway", True), ("sway removed", False)):
        t0 = time.perf_counter()
        pelvis, joints = plan_motion(p, sway)
        robot = p.problem.robot
        runs[name] = replay(robot, robot.frontal, p.t, pelvis, p.final.trunk, joints)
        errors[name] = _summary(name, p, runs[name], planned)
        print(f"  replayed in {time.perf_counter() - t0:.2f} s")
    _figure(args.figure, p, runs, planned)
    print(f"figure: {args.figure}")
    ratio = errors["sway removed"] / errors["with its sway"]
    print(f"lateral CoP error without the sway / with it: {ratio:.1f}")
    print(f"replay3d_cop_error_y_m: {errors['with its sway']:.4f}")


if __name__ == "__main__":
    main()
