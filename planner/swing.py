"""Polynomial ankle and hip-height planner for the crossing steps (paper §IV.B, eqs. 5-6).

For each foot crossing the obstacle, three 7th-order polynomials (eq. 5) — ankle X_a,
Z_a and the foot angle q_a (the sole's pitch relative to the floor) — meet position,
velocity and acceleration at lift-off and touch-down (at rest, flat) and two
intermediate collision-free points at t1 and t2, spread evenly over the swing:

- leading (first) leg: P1 with the foot entirely in front of the boundary's near face
  and its sole ``apex_clearance`` above the boundary, P2 the same past the far face;
- trailing (second) leg, the "bent knee directed downwards" case: P1 with the foot still
  in front of the obstacle and the knee as close to o2 as the margin allows; P2 with
  the foot already past the far face, just over the far top corner o3.

Each point is found by a small vectorised search over ankle positions and foot angles
at the hip position the first preview loop gives at that time (a coarse grid, then a
fine one around the best), keeping only configurations whose whole leg outline stays
``point_margin`` away from the boundary, with the knee within [q_min, limit].

If the trailing leg still meets the boundary between P1 and P2, the 6th-order hip-height
variation ΔZ_h (eq. 6a) rises from and returns to zero (position, velocity and
acceleration) over the whole single support, its maximum sized so that lifting hip and
ankle together by ΔZ_h (eqs. 6b, 6c) clears the top of the boundary; the lift a sample
needs is exact because a common vertical shift keeps the joint angles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from planner.collision import leg_segments, segments_box_distance
from planner.feasibility import knee_reach
from planner.footholds import Step
from planner.kinematics import leg_ik
from planner.polynomials import Condition, Poly, boundary, fit
from planner.problem import Boundary
from planner.robot import RobotModel

Role = Literal["leading", "trailing"]

PITCHES = np.radians([-30.0, -15.0, 0.0, 15.0])  # rad, candidate foot angles at P1/P2
POINT_MARGIN = 0.015  # m, P1/P2 distance from the safety boundary
FLOOR_CLEARANCE = 0.01  # m, lowest foot point above the floor at P1/P2
LAND_SHORT = 0.0  # m, leading P2 short of the landing ankle x
REACH_USE = 0.98  # share of the q_min reach the ankle path may use next to P1/P2


@dataclass(frozen=True, eq=False)
class Chord:
    """A stretch of the ankle path between a candidate point A and a known point: the
    ankle at sample k is w_k A + (1 − w_k) other, the hip at (hip_x_k, hip_z_k)."""

    hip_x: np.ndarray  # m
    hip_z: np.ndarray  # m
    other: tuple[float, float]  # m
    w: np.ndarray  # weights of A per sample


def _smooth(s: np.ndarray) -> np.ndarray:
    # Rest-to-rest progress (a quintic): how a polynomial leaves or reaches a rest end.
    return s**3 * (10 - 15 * s + 6 * s * s)


def _chord(
    t: np.ndarray,
    hx: np.ndarray,
    hz: np.ndarray,
    ta: float,
    tb: float,
    other: tuple[float, float],
    kind: str,
) -> Chord:
    T = float(t[1] - t[0])
    ks = np.unique(np.linspace(round(ta / T), round(tb / T), 9).round().astype(int))
    s = (t[ks] - ta) / (tb - ta)
    w = {"from_rest": _smooth(s), "to_rest": 1 - _smooth(s), "between": s}[kind]
    return Chord(hx[ks], hz[ks], other, w)


@dataclass(frozen=True)
class SwingPoint:
    t: float  # s
    x: float  # m, ankle
    z: float  # m, ankle
    pitch: float  # rad, foot angle


@dataclass(frozen=True)
class Swing:
    """One crossing swing: the base polynomials of eq. 5 and their control points."""

    step: Step
    role: Role
    p1: SwingPoint
    p2: SwingPoint
    x: Poly  # X_a(t), m
    z: Poly  # Z_a(t), m
    pitch: Poly  # q_a(t), rad

    @property
    def times(self) -> tuple[float, float, float, float]:
        return (self.step.t_lift, self.p1.t, self.p2.t, self.step.t_land)


def _polys(step: Step, za: float, p1: SwingPoint, p2: SwingPoint) -> tuple[Poly, Poly, Poly]:
    t0, t3 = step.t_lift, step.t_land

    def poly(a: float, b: float, c: float, d: float) -> Poly:
        conds = boundary(t0, a) + [Condition(p1.t, 0, b), Condition(p2.t, 0, c)]
        return fit(t0, t3, conds + boundary(t3, d))

    return (
        poly(step.x_from, p1.x, p2.x, step.x_to),
        poly(za, p1.z, p2.z, za),
        poly(0.0, p1.pitch, p2.pitch, 0.0),
    )


def _search(
    robot: RobotModel,
    b: Boundary,
    hip: tuple[float, float],
    role: Role,
    which: int,
    apex: float,
    center: tuple[float, float] | None,
    half: float,
    step: float,
    x_land: float,
    chords: tuple[Chord, ...] = (),
) -> tuple[float, float, float] | None:
    """Best (ankle x, ankle z, pitch) for P1 (which=1) or P2 (which=2), or None.

    ``chords``: the stretches of path next to the point, along which the ankle must stay
    within the leg's reach of the moving hip (a polynomial stays close to its chords)."""
    hx, hz = hip
    za = robot.ankle_height
    foot = np.asarray(robot.outlines.foot)
    d_max = knee_reach(robot)
    if center is None:
        cx, cz = (
            (b.x0 - robot.foot.toe, hz - 0.3)
            if which == 1
            else (b.x1 + robot.foot.heel, b.top + za)
        )
        cx = np.clip(cx, hx - d_max, hx + d_max)
    else:
        cx, cz = center
    gx = np.arange(cx - half, cx + half + 1e-9, step)
    gz = np.arange(max(cz - half, FLOOR_CLEARANCE + za - 0.1), cz + half + 1e-9, step)
    AX, AZ, PI = (a.ravel() for a in np.meshgrid(gx, gz, PITCHES, indexing="ij"))
    d = np.hypot(AX - hx, AZ - hz)
    ok = (d <= d_max) & (d > 0.05)
    if not ok.any():
        return None
    for ch in chords:
        qx = ch.w[None, :] * AX[:, None] + (1 - ch.w[None, :]) * ch.other[0]
        qz = ch.w[None, :] * AZ[:, None] + (1 - ch.w[None, :]) * ch.other[1]
        ok &= (np.hypot(qx - ch.hip_x, qz - ch.hip_z) <= REACH_USE * d_max).all(axis=1)
    if not ok.any():
        return None
    AX, AZ, PI = AX[ok], AZ[ok], PI[ok]
    leg = leg_ik(robot, hx, hz, AX, AZ, PI, clip=True)
    knee = leg.thigh - leg.shank
    ok = knee <= robot.joint_limits.knee[1]
    s = leg_segments(robot, np.full(AX.shape, hx), np.full(AX.shape, hz), leg)
    clear = segments_box_distance(s.p, s.q, b.x0, b.x1, b.top).min(axis=-1)
    ok &= clear >= POINT_MARGIN
    # The foot outline in world coordinates: before / past the boundary, above the floor.
    c, sn = np.cos(PI)[:, None], np.sin(PI)[:, None]
    fx = AX[:, None] + c * foot[None, :, 0] - sn * foot[None, :, 1]
    fz = AZ[:, None] + sn * foot[None, :, 0] + c * foot[None, :, 1]
    ok &= fz.min(axis=1) >= FLOOR_CLEARANCE
    f_lo, f_hi, f_bottom = fx.min(axis=1), fx.max(axis=1), fz.min(axis=1)
    if which == 1:
        ok &= f_hi <= b.x0 - POINT_MARGIN
    elif role == "leading":  # high above the top: the ankle past the far face is enough
        ok &= AX >= b.x1
    else:  # past the far face, or above the top and over the landing side of o3
        ok &= (f_lo >= b.x1 + POINT_MARGIN) | ((f_lo > b.x1) & (f_bottom >= b.top + POINT_MARGIN))
    if role == "leading":
        ok &= f_bottom >= b.top + apex
        # P2 a little short of the landing: the foot then comes down moving forward,
        # rather than overshooting the landing and coming back (7th-order ringing).
        tx = b.x0 - robot.foot.toe - POINT_MARGIN if which == 1 else x_land - LAND_SHORT
        cost = np.hypot(AX - tx, AZ - (b.top + apex + za))
    elif which == 1:
        kx = hx + robot.thigh_length * np.sin(leg.thigh)
        kz = hz - robot.thigh_length * np.cos(leg.thigh)
        # knee axis near o2, the foot kept low (lifting it high disturbs the ZMP)
        cost = np.hypot(kx - b.x0, kz - b.top) + 0.3 * (AZ - za)
    else:
        cost = np.hypot(AX - x_land, AZ - (b.top + za + POINT_MARGIN))  # just over o3
    # Prefer a flatter foot and a less bent knee when they cost little.
    cost = cost + 0.02 * np.abs(PI) + 0.02 * knee
    if not ok.any():
        return None
    k = int(np.argmin(np.where(ok, cost, np.inf)))
    return float(AX[k]), float(AZ[k]), float(PI[k])


def plan_swing(
    robot: RobotModel,
    b: Boundary,
    step: Step,
    role: Role,
    hip_x: Poly | np.ndarray,
    t: np.ndarray,
    hip_z: np.ndarray,
    apex: float,
    previous: Swing | None = None,
) -> Swing | None:
    """P1, P2 and the eq. 5 polynomials for one crossing swing (None if no P1/P2 exists).

    ``previous`` (the first run's swing) centres a narrow search on its points: after
    the second preview loop the hip has moved only a little (paper §IV.D)."""
    za = robot.ankle_height
    span = step.t_land - step.t_lift
    T = float(t[1] - t[0])
    fracs = (1 / 3, 2 / 3)
    if previous is not None:
        fracs = tuple((p.t - step.t_lift) / span for p in (previous.p1, previous.p2))  # type: ignore[assignment]
    pts: list[SwingPoint] = []
    hx_all = np.asarray(hip_x, dtype=float)
    p0, p3 = (step.x_from, za), (step.x_to, za)
    for _ in range(2):  # P1/P2 at even times, then again at chord-length times
        pts = []
        for which, frac in zip((1, 2), fracs, strict=True):
            prev = None if previous is None else (previous.p1 if which == 1 else previous.p2)
            # If the hip is still too far from the foot's next stretch, try the point a
            # little later (the cart-table's CoG is slow early in a long single support).
            best, tk = None, 0.0
            for late in (0.0, 0.05, 0.1, 0.15) if previous is None else (0.0,):
                f_k = min(frac + late, 0.9)
                if which == 2 and f_k < (pts[0].t - step.t_lift) / span + 0.1:
                    continue
                k = int(round((step.t_lift + f_k * span) / T))
                tk = float(t[k])
                hip = (float(hx_all[k]), float(hip_z[k]))
                if which == 1:
                    chords = (_chord(t, hx_all, hip_z, step.t_lift, tk, p0, "from_rest"),)
                else:
                    p1 = (pts[0].x, pts[0].z)
                    chords = (
                        _chord(t, hx_all, hip_z, pts[0].t, tk, p1, "between"),
                        _chord(t, hx_all, hip_z, tk, step.t_land, p3, "to_rest"),
                    )
                best = _point(robot, b, hip, role, which, apex, prev, step.x_to, chords)
                if best is not None:
                    break
            if best is None:
                return None
            pts.append(SwingPoint(tk, *best))
        if previous is not None:
            break  # the second run keeps the first run's timing
        chords = np.hypot(
            np.diff([step.x_from, pts[0].x, pts[1].x, step.x_to]),
            np.diff([za, pts[0].z, pts[1].z, za]),
        )
        c = np.cumsum(chords) / max(chords.sum(), 1e-9)
        # "An equal distribution of the intermediate points" (§IV.B): even progress along
        # the path keeps the 7th-order polynomials from ringing; kept within [0.2, 0.8].
        fracs = (float(np.clip(c[0], 0.2, 0.6)), float(np.clip(c[1], c[0] + 0.15, 0.8)))
        if previous is None and all(
            abs(a - b_) < 0.02 for a, b_ in zip(fracs, (1 / 3, 2 / 3), strict=True)
        ):
            break
    x, z, pitch = _polys(step, za, pts[0], pts[1])
    return Swing(step, role, pts[0], pts[1], x, z, pitch)


def _point(
    robot: RobotModel,
    b: Boundary,
    hip: tuple[float, float],
    role: Role,
    which: int,
    apex: float,
    prev: SwingPoint | None,
    x_land: float,
    chords: tuple[Chord, ...],
) -> tuple[float, float, float] | None:
    """A narrow search around the previous point, else a coarse then a fine search."""
    args = (robot, b, hip, role, which, apex)
    if prev is not None:
        best = _search(*args, (prev.x, prev.z), 0.03, 0.005, x_land, chords)
        if best is not None:
            return best
    coarse = _search(*args, None, 0.35, 0.025, x_land, chords)
    if coarse is None:
        return None
    return _search(*args, coarse[:2], 0.025, 0.005, x_land, chords) or coarse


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
