"""The foot planner between the two preview loops: B2 and B3 of Fig. 8 (paper §IV.B-D).

For both crossing swings: P1/P2 and the base polynomials (eq. 5, :mod:`planner.chain.swing`),
the trailing leg's hip-height variation ΔZ_h (eq. 6) where its knee would touch the
boundary between P1 and P2, and the adapter (eqs. 7-9, :mod:`planner.chain.adapter`). Run once
on the first loop's hip, and again on the hip the second loop corrected, with the first
run's swings and corrections remembered (§IV.D).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from planner.chain.adapter import adapt
from planner.chain.feasibility import knee_reach
from planner.chain.footholds import Gait, Step
from planner.chain.lateral import leg_offsets
from planner.chain.motion import Motion
from planner.chain.points import HipPath, Role
from planner.chain.preview import gains_for
from planner.chain.swing import Swing, hip_variation, lift_needed, plan_swing, violations
from planner.errors import infeasible
from planner.problem import Problem, other
from planner.robot.kinematics import leg_ik
from planner.robot.model import RobotModel

KEEP_VIOLATIONS = 40.0  # violation score below which a re-run keeps the earlier swing


@dataclass(frozen=True)
class CrossingResult:
    motion: Motion
    swings: tuple[Swing, ...]
    corrections: int
    lift: float  # m, peak ΔZ_h (0 when none)
    offsets: tuple[tuple[np.ndarray, np.ndarray], ...]  # m, adapter corrections per swing
    ankles: tuple[tuple[np.ndarray, np.ndarray], ...]  # m, adapted ankle x, z (no ΔZ_h)


def plan_crossings(
    problem: Problem,
    gait: Gait,
    m: Motion,
    hip_z_base: np.ndarray,
    previous: CrossingResult | None,
) -> CrossingResult:
    """B2 and B3 of Fig. 8 for both crossing swings. ``previous`` (the run before the
    second preview loop) centres the P1/P2 search and seeds the adapter with its
    corrections: they are remembered, so the second run only adds small ones (§IV.D)."""
    robot, b = problem.robot, problem.boundary
    T = problem.sample_time
    hip_range = problem.enforce_hip_range  # also planned for, not only checked
    t = m.t
    hip_z = hip_z_base.copy()
    swings, offsets, ankles, total, peak = [], [], [], 0, 0.0
    crossing = [s for s in gait.steps if s.kind in ("first_over", "second_over")]
    frontal = robot.frontal if problem.plane == "3d" else None
    offsets_3d = leg_offsets(gains_for(problem), gait, frontal, t) if frontal else None
    tracks = {"left": m.left, "right": m.right}
    # P1/P2 of both swings before any adapter: a swing's points do not depend on the
    # other's adaptation (it changes only that foot's samples; the hip height changes
    # only in the trailing swing's own samples, below), and a straddle without points is
    # then refused before the leading leg's adapter runs (0.17 s of a 0.19 s refusal).
    planned = [_swing(problem, step, m, hip_z, previous, i) for i, step in enumerate(crossing)]
    for i, (step, sw) in enumerate(zip(crossing, planned, strict=True)):
        role = _role(step)
        prev = previous.swings[i] if previous else None
        n0, n3 = round(step.t_lift / T), round(step.t_land / T)
        sl = slice(n0, n3 + 1)
        ts = t[sl]
        lift = np.zeros(ts.shape)
        if role == "trailing":
            bx, bz = sw.ankle(ts, m.hip_x[sl], hip_z[sl])
            leg = leg_ik(robot, m.hip_x[sl], hip_z[sl], bx, bz, sw.pitch(ts), clip=True)
            n1, n2 = round(sw.p1.t / T) - n0, round(sw.p2.t / T) - n0
            need = lift_needed(robot, b, m.hip_x[sl], hip_z[sl], leg, 0.01)
            need[:n1] = 0.0
            need[n2 + 1 :] = 0.0
            stance = tracks[other(step.foot)]
            max_lift = _max_lift(robot, m.hip_x[sl], hip_z[sl], stance.x[sl], stance.z[sl])
            var = hip_variation(step, ts, need, max_lift)
            if var is not None:
                poly, h = var
                lift = poly(ts)
                hip_z[sl] = hip_z[sl] + lift
                peak = max(peak, h)
        bx, bz = sw.ankle(ts, m.hip_x[sl], hip_z[sl] - lift)
        seed = None
        if previous is not None and prev is not None and sw.p1 == prev.p1 and sw.p2 == prev.p2:
            # Same swing: start from where the earlier run put the ankle (the second loop
            # compensated that motion), not from its polynomials re-evaluated on the new hip.
            px, pz = previous.ankles[i]
            seed = (px - bx, pz - bz)
        elif previous is not None:
            seed = previous.offsets[i]
        lateral = offsets_3d[step.foot][sl] if offsets_3d else None
        ad = adapt(robot, b, sw, ts, m.hip_x[sl], hip_z[sl], lift, seed, hip_range, lateral)
        total += ad.corrections
        offsets.append((ad.x - bx, ad.z - bz))
        ankles.append((ad.x, ad.z))
        tr = tracks[step.foot]
        x, z, pitch = tr.x.copy(), tr.z.copy(), tr.pitch.copy()
        # Never below its resting height: the hip-frame polynomials meet the hip's
        # finite-difference velocity at the rest ends, which leaves the world ankle a few
        # um under it next to them (tens of um at 20 ms samples).
        x[sl], z[sl], pitch[sl] = ad.x, np.maximum(ad.z + lift, robot.ankle_height), ad.pitch
        tracks[step.foot] = replace(tr, x=x, z=z, pitch=pitch)
        swings.append(sw)
    out = replace(m, hip_z=hip_z, left=tracks["left"], right=tracks["right"])
    return CrossingResult(out, tuple(swings), total, peak, tuple(offsets), tuple(ankles))


def _role(step: Step) -> Role:
    return "leading" if step.kind == "first_over" else "trailing"


def _swing(
    problem: Problem,
    step: Step,
    m: Motion,
    hip_z: np.ndarray,
    previous: CrossingResult | None,
    i: int,
) -> Swing:
    """The ``i``-th crossing swing's P1/P2 and polynomials (B2), or the refusal."""
    robot, b, T = problem.robot, problem.boundary, problem.sample_time
    role = _role(step)
    prev = previous.swings[i] if previous else None
    sl = slice(round(step.t_lift / T), round(step.t_land / T) + 1)
    kept = (
        previous is not None
        and prev is not None
        and _still_fits(problem, previous.ankles[i], prev, m.t[sl], m.hip_x[sl], hip_z[sl])
    )
    hp = HipPath(m.t, m.hip_x, hip_z)
    hip_range = problem.enforce_hip_range  # also planned for, not only checked
    sw = (
        prev
        if kept
        else plan_swing(robot, b, step, role, hp, problem.gait.apex_clearance, prev, hip_range)
    )
    if sw is None:
        raise infeasible(
            f"no collision-free intermediate posture (P1/P2, §IV.B) for the {role} "
            f"{step.foot} leg: the obstacle is too high or too wide for the swing leg "
            "at this hip height",
            stage="points",
        )
    return sw


def _still_fits(
    problem: Problem,
    ankles: tuple[np.ndarray, np.ndarray],
    sw: Swing,
    ts: np.ndarray,
    hx: np.ndarray,
    hz: np.ndarray,
) -> bool:
    """The earlier run's adapted swing needs at most small repairs on the new hip: keep
    it (no new P1/P2 search), so the motion the second loop compensated is changed least."""
    bad = float(
        violations(problem.robot, problem.boundary, hx, hz, ankles[0], ankles[1], sw.pitch(ts))
    )
    return bad <= KEEP_VIOLATIONS


def _max_lift(robot: RobotModel, hx, hz, ax, az) -> float:
    """Largest common hip lift (m) keeping the stance knee bent at least q_min."""
    dx = np.asarray(ax) - hx
    room = np.sqrt(np.maximum(knee_reach(robot) ** 2 - dx**2, 0.0)) - (hz - az)
    return float(max(room.min() - 1e-4, 0.0))
