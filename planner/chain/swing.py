"""Polynomial ankle and hip-height planner for the crossing steps (paper §IV.B, eqs. 5-6).

For each foot crossing the obstacle, three 7th-order polynomials (eq. 5) — ankle X_a,
Z_a and the foot angle q_a (the sole's pitch relative to the floor) — meet position,
velocity and acceleration at lift-off and touch-down (the foot at rest, flat) and two
intermediate collision-free points P1 at t1 and P2 at t2 (:mod:`planner.chain.points`): the
leading leg's over the boundary to above its landing, the trailing leg's in the "bent
knee directed downwards" case.

"The collision free calculations of the intermediate points are related to absolute
position of the hip" (§IV.B): we write the ankle polynomials in the hip's translating
frame, X_a(t) = X_h(t) + Σ a_i t^i (likewise Z_a), with the end conditions that make the
foot rest on the floor. The leg's reach is then a fixed disc in the polynomial's own
coordinates, while the cart-table's CoG (which waits over the stance foot, then runs)
carries the foot along; absolute polynomials had to fight that motion.

t1 and t2 are tried from a short list (even spacing first, then spacing by the path's
chord lengths, "an equal distribution of the intermediate points" read as even progress),
and the timing whose base polynomials break the fewest constraints wins; the search stops
PATIENCE timings after the last improvement.

If the trailing leg still meets the boundary between P1 and P2, the 6th-order hip-height
variation ΔZ_h (eq. 6a) rises from and returns to zero (position, velocity and
acceleration) over the whole single support, its maximum sized so that lifting hip and
ankle together by ΔZ_h (eqs. 6b, 6c) clears the top of the boundary; the lift a sample
needs is exact because a common vertical shift keeps the joint angles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.chain.feasibility import knee_reach
from planner.chain.footholds import Step
from planner.chain.points import HipPath, Role, SwingPoint, candidate_pairs
from planner.chain.polynomials import Condition, Poly, boundary, fit
from planner.robot.collision import Boundary, leg_hits_box, leg_segments
from planner.robot.kinematics import leg_ik
from planner.robot.model import RobotModel

# (t1, t2) as fractions of the swing, tried in order (chord-length retimings are
# inserted as they are found) until the base polynomials are clean.
TIMINGS = (
    (1 / 3, 2 / 3),
    (0.25, 0.6),
    (0.4, 0.7),
    (0.3, 0.75),
    (0.2, 0.55),
    (0.45, 0.75),
    (0.15, 0.5),
    (0.5, 0.85),
    (0.6, 0.9),
)
GOOD_ENOUGH = 3.0  # a score the adapter fixes easily: stop trying timings
# Timings (with candidates) tried after the last one that improved the best score: the
# search then stops. Measured on the paper's case: the best leading and trailing timings
# were the first and second with candidates; the 8 tried after them cost 1.1 s of 2.1 s.
PATIENCE = 2
KEEP_SCORE = 20.0  # the first run's swing is kept below this score (its adapter copes)
ACC_SOFT = 12.0  # m/s², ankle acceleration above which a timing is penalised
ACC_WEIGHT = 5.0  # score per m/s² above ACC_SOFT (a colliding sample scores 1)
OVERSHOOT = 0.05  # m, tolerated overshoot of the path beyond its control points
# The frame of the ankle polynomials: the trailing foot leaves while the hip runs over the
# front foot (hip frame: reach is a fixed disc); the leading foot lands next to the
# boundary's far face, where a world-frame descent stays where it is put.
FRAME: dict[str, float] = {"leading": 0.0, "trailing": 1.0}


@dataclass(frozen=True)
class Swing:
    """One crossing swing: the eq. 5 polynomials (ankle relative to the hip, foot angle)."""

    step: Step
    role: Role
    p1: SwingPoint
    p2: SwingPoint
    rx: Poly  # X_a − f X_h, m
    rz: Poly  # Z_a − f Z_h, m
    pitch: Poly  # q_a(t), rad
    frame: float = 1.0  # f: 1 for the hip frame, 0 for the world frame

    @property
    def times(self) -> tuple[float, float, float, float]:
        return (self.step.t_lift, self.p1.t, self.p2.t, self.step.t_land)

    def ankle(
        self, t: np.ndarray, hip_x: np.ndarray, hip_z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """World ankle (m) at samples ``t`` for the hip at those samples."""
        return self.frame * hip_x + self.rx(t), self.frame * hip_z + self.rz(t)


State = tuple[float, float, float]


def _scaled(s: tuple[State, State], f: float) -> tuple[State, State]:
    (a, b, c), (d, e, g) = s
    return (f * a, f * b, f * c), (f * d, f * e, f * g)


def _polys(
    step: Step, za: float, hp: HipPath, p1: SwingPoint, p2: SwingPoint, f: float
) -> tuple[Poly, Poly, Poly]:
    t0, t3 = step.t_lift, step.t_land
    (hx0, hz0), (hx3, hz3) = (_scaled(hp.state(tk), f) for tk in (t0, t3))
    h1 = (f * hp.at(p1.t)[0], f * hp.at(p1.t)[1])
    h2 = (f * hp.at(p2.t)[0], f * hp.at(p2.t)[1])

    def poly(
        a: float,
        h0: tuple[float, float, float],
        b: float,
        c: float,
        d: float,
        h3: tuple[float, float, float],
    ) -> Poly:
        # The foot at rest at both ends: relative velocity and acceleration are the hip's,
        # reversed.
        conds = [
            *boundary(t0, a - h0[0], -h0[1], -h0[2]),
            Condition(p1.t, 0, b),
            Condition(p2.t, 0, c),
        ]
        return fit(t0, t3, conds + boundary(t3, d - h3[0], -h3[1], -h3[2]))

    rx = poly(step.x_from, hx0, p1.x - h1[0], p2.x - h2[0], step.x_to, hx3)
    rz = poly(za, hz0, p1.z - h1[1], p2.z - h2[1], za, hz3)
    pitch = fit(
        t0,
        t3,
        [
            *boundary(t0, 0.0),
            Condition(p1.t, 0, p1.pitch),
            Condition(p2.t, 0, p2.pitch),
            *boundary(t3, 0.0),
        ],
    )
    return rx, rz, pitch


def plan_swing(
    robot: RobotModel,
    b: Boundary,
    step: Step,
    role: Role,
    hp: HipPath,
    apex: float,
    previous: Swing | None = None,
    hip_range: bool = False,
) -> Swing | None:
    """P1, P2 and the eq. 5 polynomials for one crossing swing (None if no P1/P2 exists).

    ``previous`` (the first run's swing) is kept when it still works on the new hip:
    the second loop compensated exactly that motion (§IV.D); else its timing and points
    are tried first. ``hip_range``: P1 and P2 with the hip within its range."""
    za = robot.ankle_height
    span = step.t_land - step.t_lift
    fr = FRAME[role]
    best: tuple[float, Swing] | None = None
    times = list(TIMINGS)
    if previous is not None:
        rx, rz, pitch = _polys(step, za, hp, previous.p1, previous.p2, fr)
        sw = Swing(step, role, previous.p1, previous.p2, rx, rz, pitch, fr)
        score = float(_scores(robot, b, [sw], hp)[0])
        if score < KEEP_SCORE:
            return sw
        best = (score, sw)
        # Else the first run's timing, narrowly around its points, and two alternatives.
        times = [((previous.p1.t - step.t_lift) / span, (previous.p2.t - step.t_lift) / span)]
        times += list(TIMINGS[:2])
    tried: set[tuple[float, float]] = set()
    stale = 0  # timings with candidates since the best improved
    while times and stale < PATIENCE:
        fracs = times.pop(0)
        key = (round(fracs[0], 2), round(fracs[1], 2))
        if key in tried:
            continue
        tried.add(key)
        prev = None if previous is None else (previous.p1, previous.p2)
        pairs = candidate_pairs(robot, b, step, role, hp, apex, fracs, prev, fr, hip_range)
        if pairs and len(tried) <= len(TIMINGS):
            times.insert(0, _chord_timing(step, za, hp, *pairs[0], fr))
        stale += bool(pairs)
        sws = [Swing(step, role, p1, p2, *_polys(step, za, hp, p1, p2, fr), fr) for p1, p2 in pairs]
        # Ties go to the most even timing (§IV.B).
        even = 1e-3 * (abs(fracs[0] - 1 / 3) + abs(fracs[1] - 2 / 3))
        for sw, score in zip(sws, _scores(robot, b, sws, hp) + even if sws else [], strict=True):
            if best is None or score < best[0]:
                best, stale = (float(score), sw), 0
        if best is not None and best[0] < GOOD_ENOUGH:
            break
    return None if best is None else best[1]


def _chord_timing(
    step: Step, za: float, hp: HipPath, p1: SwingPoint, p2: SwingPoint, f: float
) -> tuple[float, float]:
    """t1, t2 spaced by the chord lengths of the path in the polynomials' frame."""
    pts = [
        (step.x_from - f * hp.at(step.t_lift)[0], za - f * hp.at(step.t_lift)[1]),
        (p1.x - f * hp.at(p1.t)[0], p1.z - f * hp.at(p1.t)[1]),
        (p2.x - f * hp.at(p2.t)[0], p2.z - f * hp.at(p2.t)[1]),
        (step.x_to - f * hp.at(step.t_land)[0], za - f * hp.at(step.t_land)[1]),
    ]
    xy = np.asarray(pts)
    c = np.cumsum(np.hypot(*np.diff(xy, axis=0).T))
    c = c / max(float(c[-1]), 1e-9)
    f1 = float(np.clip(c[0], 0.1, 0.6))
    return f1, float(np.clip(c[1], f1 + 0.15, 0.9))


def violations(
    robot: RobotModel,
    b: Boundary,
    hx: np.ndarray,
    hz: np.ndarray,
    ax: np.ndarray,
    az: np.ndarray,
    pitch: np.ndarray,
) -> np.ndarray:
    """Colliding samples plus out-of-reach or over-folded samples (and their excess in
    cm) of a sampled swing-leg motion: 0 when the adapter has nothing to do. Arrays
    [..., sample]; one number per leading index (a float for 1-D input)."""
    dist = np.hypot(ax - hx, az - hz)
    fold = knee_reach(robot, robot.joint_limits.knee[1])
    far = np.maximum(dist - knee_reach(robot), fold - dist)
    leg = leg_ik(robot, hx, hz, ax, az, pitch, clip=True)
    hits = leg_hits_box(robot, hx, hz, leg, b)
    return hits.sum(-1) + (far > 0).sum(-1) + 100.0 * np.maximum(far, 0.0).sum(-1)


def _scores(robot: RobotModel, b: Boundary, sws: list[Swing], hp: HipPath) -> np.ndarray:
    """How badly each swing's base polynomials break the constraints (swings of one
    step, scored in one numpy call): colliding samples plus out-of-reach or over-folded
    samples (and their excess in cm), the peak ankle acceleration above ACC_SOFT (m/s²),
    and ringing beyond the control points."""
    step = sws[0].step
    sl = slice(hp.k(step.t_lift), hp.k(step.t_land) + 1)
    ts, hx, hz = hp.t[sl], hp.x[sl], hp.z[sl]
    ax, az = (np.stack(v) for v in zip(*(sw.ankle(ts, hx, hz) for sw in sws), strict=True))
    pitch = np.stack([sw.pitch(ts) for sw in sws])
    T = float(hp.t[1] - hp.t[0])
    acc = np.hypot(np.diff(ax, 2), np.diff(az, 2)).max(axis=-1) / (T * T)
    bad = violations(robot, b, hx, hz, ax, az, pitch)
    z_cap = np.array([max(sw.p1.z, sw.p2.z, b.top + robot.ankle_height) for sw in sws])
    ring = np.maximum(az - (z_cap + OVERSHOOT)[:, None], 0.0).sum(-1)
    ring += np.maximum(step.x_from - OVERSHOOT - ax, 0.0).sum(-1)
    ring += np.maximum(ax - step.x_to - OVERSHOOT, 0.0).sum(-1)
    return bad + ACC_WEIGHT * np.maximum(acc - ACC_SOFT, 0.0) + 100.0 * ring


def lift_needed(
    robot: RobotModel,
    b: Boundary,
    hip_x: np.ndarray,
    hip_z: np.ndarray,
    leg,
    margin: float,
) -> np.ndarray:
    """Vertical lift (m) per sample that takes the whole leg over the boundary's top
    (0 where the leg is clear): a common shift of hip and ankle keeps the joint angles."""
    s = leg_segments(robot, hip_x, hip_z, leg)
    p, q = s.p, s.q
    # The part of each segment above [x0, x1]: its lowest point is at a clipped end.
    dx = q[..., 0] - p[..., 0]
    safe = np.where(np.abs(dx) < 1e-12, 1e-12, dx)
    ta = np.clip((b.x0 - p[..., 0]) / safe, 0.0, 1.0)
    tb = np.clip((b.x1 - p[..., 0]) / safe, 0.0, 1.0)
    lo, hi = np.minimum(ta, tb), np.maximum(ta, tb)
    over = np.where(
        np.abs(dx) < 1e-12,
        (p[..., 0] > b.x0 - margin) & (p[..., 0] < b.x1 + margin),
        hi > lo,
    )
    z_lo = np.minimum(
        p[..., 1] + lo * (q[..., 1] - p[..., 1]), p[..., 1] + hi * (q[..., 1] - p[..., 1])
    )
    need = np.where(over, b.top + margin - z_lo, 0.0)
    return np.maximum(need.max(axis=-1), 0.0)


def hip_variation(
    step: Step, t: np.ndarray, need: np.ndarray, max_lift: float
) -> tuple[Poly, float] | None:
    """ΔZ_h of eq. 6a over the single support (None when no lift is needed).

    Zero position, velocity and acceleration at lift-off and touch-down and the peak
    ``h`` at t_peak (the time of the largest need, kept inside the middle of the span):
    seven conditions, a 6th-order polynomial. h is the smallest peak whose bump covers
    the need at every sample, capped at ``max_lift`` (the stance knee's reach)."""
    if not np.any(need > 0):
        return None
    t0, t3 = step.t_lift, step.t_land
    k = int(np.argmax(need))
    tp = float(np.clip(t[k], t0 + 0.3 * (t3 - t0), t0 + 0.7 * (t3 - t0)))
    unit = fit(t0, t3, boundary(t0, 0.0) + boundary(t3, 0.0) + [Condition(tp, 0, 1.0)])
    shape = unit(t)
    m = (need > 0) & (shape > 1e-3)
    h = float(np.max(need[m] / shape[m])) if m.any() else float(need.max())
    h = min(h, max_lift)
    return Poly(t0, t3, unit.coef * h), h
