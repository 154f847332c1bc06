"""The frontal cart-table on the paper's case (issue 27 groundwork, planner.chain.lateral):
HRP-2's feet at ±0.095 m, the lateral ZMP reference at the stance sole's centre in single
support and a ramp across each double support, the lateral preview on the sagittal gains.

For the crossing's double support (``over_double``: the default 0.04 s, and longer) prints
the largest lateral ZMP error of the cart-table against its reference, the smallest margin
inside the soles, the CoG's lateral sway and its peak lateral acceleration and jerk there;
then the ratio of the default's peak jerk to that with a normal step's 0.1 s (the
baseline, in the same run). Then the two loops on the paper's executable plan
(planner.chain.lateral_loops: the 3-D legs' lateral multibody ZMP): its largest error
after loop 1 (the baseline), after loop 2 and two more, the margin in the soles, the roll
joints' ranges and peak speeds, the pelvis sway. Last line ``lateral_zmp_error_m: X``
(after the loops).

    python bench/lateral.py [--grid]

``--grid``: the 7 x 5 grid's plans (1.0 m, 3 cm margins; the default request, in 3-D):
per executable obstacle the lateral ZMP error, the 2-D margin in the support polygon, the
CoG's sway, the yaw and roll joints' peak speed and torque against HRP-2's limits and the
share of their ranges left; then the worst of each over the grid. Last line
``grid_3d_executable: N``.
"""

from __future__ import annotations

import numpy as np

import planner
import planner.api as api
from planner.chain.delta import check_feasibility
from planner.chain.footholds import gait_for, sample_times
from planner.chain.lateral import lateral_motion, lateral_support
from planner.chain.lateral_loops import lateral_loops
from planner.chain.preview import gains_for, preview
from planner.robot.frontal import hrp2_frontal


def grid() -> None:
    """The 3-D documents of the grid (the default request; see --grid)."""
    from planner.errors import Problem

    total = 0
    worst = {"speed": (0.0, ""), "torque": (0.0, ""), "range": (1.0, "")}
    low_margin, high_error = (np.inf, ""), (0.0, "")
    for h in (0.02, 0.05, 0.10, 0.15, 0.20, 0.25, 0.30):
        for w in (0.02, 0.05, 0.10, 0.20, 0.30):
            req = {
                "obstacle": {"height": h, "width": w, "distance": 1.0},
                "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
            }
            try:
                doc = planner.plan(req).document()
            except Problem:
                continue
            total += 1
            name = f"{h:.2f} x {w:.2f} m"
            d, robot = doc["diagnostics"], doc["robot"]
            peaks = {k: v for k, v in d["joint_peaks_3d"].items() if k.split("_", 1)[1] in LATERAL}
            speed = max(peaks.items(), key=lambda kv: kv[1]["speed_ratio"])
            torque = max(peaks.items(), key=lambda kv: kv[1]["torque_ratio"])
            # the share of its range a yaw or roll joint leaves unused at its nearest
            room = 1.0
            for key, q in doc["trajectory"]["joints"].items():
                side, joint = key.split("_", 1)
                if joint in LATERAL:
                    lo, hi = robot["joint_limits"][joint]
                    lo, hi = (lo, hi) if side == "left" else (-hi, -lo)
                    room = min(room, min(min(q) - lo, hi - max(q)) / (hi - lo))
            for kind, (key, v) in (("speed", speed), ("torque", torque)):
                r = v[f"{kind}_ratio"]
                if r > worst[kind][0]:
                    worst[kind] = (r, f"{key} on {name}")
            if room < worst["range"][0]:
                worst["range"] = (room, name)
            if d["min_zmp_margin"] < low_margin[0]:
                low_margin = (d["min_zmp_margin"], name)
            if d["max_zmp_error_y"] > high_error[0]:
                high_error = (d["max_zmp_error_y"], name)
            print(
                f"{name}: lateral error {1000 * d['max_zmp_error_y']:.1f} mm, margin "
                f"{1000 * d['min_zmp_margin']:.1f} mm, CoG sway "
                f"{100 * d['lateral']['cog_sway']:.1f} cm; yaw/roll peak speed "
                f"{100 * speed[1]['speed_ratio']:.0f} % ({speed[0]}), torque "
                f"{100 * torque[1]['torque_ratio']:.0f} % ({torque[0]}), range left "
                f"{100 * room:.0f} %",
                flush=True,
            )
    print(f"{total} executable plans in 3-D")
    print(f"largest lateral ZMP error: {1000 * high_error[0]:.1f} mm ({high_error[1]})")
    print(f"smallest 2-D ZMP margin: {1000 * low_margin[0]:.1f} mm ({low_margin[1]})")
    for kind in ("speed", "torque"):
        r, where = worst[kind]
        print(f"largest yaw/roll {kind}: {100 * r:.0f} % of its limit ({where})")
    r, where = worst["range"]
    print(f"least range left to a yaw or roll joint: {100 * r:.0f} % ({where})")
    print(f"grid_3d_executable: {total}")


LATERAL = ("hip_yaw", "hip_roll", "ankle_roll")


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--grid", action="store_true", help="every executable plan of the grid")
    if ap.parse_args().grid:
        grid()
        return
    frontal = hrp2_frontal()
    first = None
    jerks: dict[float, float] = {}
    for od in (0.04, 0.1, 0.2, 0.3):
        req = {
            "obstacle": {"height": 0.2, "width": 0.05, "distance": 1.0},
            "gait": {"step_times": {"over_double": od}},
        }
        p = api._problem(api.parse_request(req))
        gait = gait_for(p, check_feasibility(p))
        t = sample_times(gait.t_end, p.sample_time)
        gains = gains_for(p)
        m = lateral_motion(gains, gait, frontal, t)
        res = preview(gains, m.zmp_ref)
        jerk = np.diff(res.a) / p.sample_time
        s = next(s for s in gait.steps if s.kind == "second_over")
        near = (t >= s.t_lift - s.double - 0.3) & (t <= s.t_lift + 0.3)
        err = float(np.abs(m.zmp - m.zmp_ref)[near].max())
        print(
            f"crossing double support {od:.2f} s: lateral ZMP error {100 * m.max_error:.2f} cm "
            f"(at the crossing {100 * err:.2f}), margin in the soles >= {100 * m.margin.min():.1f}"
            f" cm, CoG sway {100 * m.sway:.1f} cm, peak |CoG accel| at the crossing "
            f"{np.abs(res.a[near]).max():.2f} m/s², |jerk| {np.abs(jerk[near[:-1]]).max():.1f} m/s³"
        )
        peak = float(np.abs(jerk[near[:-1]]).max())
        jerks[od] = peak
        first = m.max_error if first is None else first
    print(f"ratio peak jerk 0.04 s / 0.10 s double support: {jerks[0.04] / jerks[0.1]:.1f}")
    print(f"cart-table lateral ZMP error, default gait: {first:.4f} m")
    plan = planner.plan(
        {
            "obstacle": {"height": 0.2, "width": 0.05, "distance": 1.0},
            "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
        }
    )
    loops = lateral_loops(
        plan.problem.robot, frontal, gains_for(plan.problem), plan.gait, plan.final
    )
    inner = slice(6, -6)
    e1 = float(np.abs(loops.zmp_first - loops.zmp_ref)[inner].max())
    e2 = float(np.abs(loops.zmp - loops.zmp_ref)[inner].max())
    lo, hi = lateral_support(plan.gait, frontal, plan.t)
    margin = float(np.minimum(loops.zmp - lo, hi - loops.zmp)[inner].min())
    print(
        f"multibody lateral ZMP error: loop 1 {100 * e1:.2f} cm, after the loops {100 * e2:.2f} cm"
    )
    print(f"ratio after / loop 1: {e2 / e1:.2f}; margin in the soles >= {100 * margin:.1f} cm")
    T = plan.problem.sample_time
    for side in ("left", "right"):
        for name, q in (("hip roll", loops.hip_roll[side]), ("ankle roll", loops.ankle_roll[side])):
            print(
                f"{side} {name}: {np.degrees(q.min()):.1f} .. {np.degrees(q.max()):.1f} deg, "
                f"peak {np.abs(np.gradient(q, T)).max():.2f} rad/s"
            )
    print(f"pelvis sway {100 * np.abs(loops.pelvis).max():.1f} cm")
    print(f"lateral_zmp_error_m: {e2:.4f}")


if __name__ == "__main__":
    main()
