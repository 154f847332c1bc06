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

``--grid``: the same on every executable plan of the 7 x 5 grid (1.0 m, 3 cm margins):
per obstacle the lateral error after the loops, the margin in the soles, the largest roll
angles against HRP-2's ranges, the 3-D torques' peaks against its limits, the 3-D legs'
overreach and the smallest knee bend (against q_min: the sway lengthens the legs); then how
many plans keep every lateral limit.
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
    """The frontal plane's pieces on every executable plan of the grid (see --grid)."""
    from planner.chain.lateral_loops import legs_3d
    from planner.errors import Problem
    from planner.robot.dynamics3d import (
        joint_torques_3d,
        leg3d,
        support_shares,
        trunk_body,
        zmp_3d,
    )

    frontal = hrp2_frontal()
    joints = frontal.joints
    assert joints is not None
    kept = total = 0
    for h in (0.02, 0.05, 0.10, 0.15, 0.20, 0.25, 0.30):
        for w in (0.02, 0.05, 0.10, 0.20, 0.30):
            req = {
                "obstacle": {"height": h, "width": w, "distance": 1.0},
                "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
            }
            try:
                plan = planner.plan(req)
            except Problem:
                continue
            total += 1
            robot, m, T = plan.problem.robot, plan.final, plan.problem.sample_time
            loops = lateral_loops(robot, frontal, gains_for(plan.problem), plan.gait, m)
            inner = slice(6, -6)
            err = float(np.abs(loops.zmp - loops.zmp_ref)[inner].max())
            lo, hi = lateral_support(plan.gait, frontal, plan.t)
            margin = float(np.minimum(loops.zmp - lo, hi - loops.zmp)[inner].min())
            worst = []
            for name in ("hip_roll", "ankle_roll"):
                for side in ("left", "right"):
                    q = (loops.hip_roll if name == "hip_roll" else loops.ankle_roll)[side]
                    a, b = joints[name].range(side)
                    worst.append((max(a - q.min(), q.max() - b) / (b - a), f"{side} {name}"))
            solved = legs_3d(robot, frontal, m, loops.pelvis)
            legs = {
                s: leg3d(robot, m.trunk, solved.hips[s], solved.joints[s]) for s in solved.joints
            }
            trunk = trunk_body(robot, m.trunk, solved.pelvis)
            zmp = zmp_3d([trunk, *(b for leg in legs.values() for b in leg.bodies)], T)
            ank = {s: solved.ankles[s][:, :2] for s in legs}
            shares = support_shares(zmp, ank["left"], ank["right"], m.left.support, m.right.support)
            tau = joint_torques_3d(trunk, legs, zmp, shares, T)
            ratio = max(
                float(np.abs(tau[f"{s}_{j}"][4:-4]).max()) / joints[j].torque
                for j in joints
                for s in ("left", "right")
            )
            knee_3d = min(float(solved.joints[s].knee.min()) for s in legs)
            out_of_range = max(worst)
            ok = (
                err < 0.004
                and margin > 0.0
                and out_of_range[0] <= 0.0
                and ratio <= 1.0
                and loops.overreach == 0.0
                and knee_3d >= robot.knee_min
            )
            kept += ok
            print(
                f"{h:.2f} x {w:.2f} m: lateral error {100 * err:.2f} cm, "
                f"margin {100 * margin:.1f} cm, "
                f"roll {'within ranges' if out_of_range[0] <= 0 else 'out: ' + out_of_range[1]}, "
                f"yaw/roll torque {100 * ratio:.0f} % of the limit, overreach "
                f"{1000 * loops.overreach:.1f} mm, smallest 3-D knee {np.degrees(knee_3d):.1f} deg"
                f"{'' if ok else '  <- breaks a lateral limit'}",
                flush=True,
            )
    print(f"lateral: {kept} of {total} executable plans keep every lateral limit")
    print(f"grid_lateral_kept: {kept}")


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
