"""Polynomial ankle and hip-height planner for the crossing steps (paper §IV.B, eqs. 5-6).

For each foot crossing the obstacle, three 7th-order polynomials (eq. 5) — ankle X_a,
Z_a and the foot angle q_a (the sole's pitch relative to the floor) — meet position,
velocity and acceleration at lift-off and touch-down (the foot at rest, flat) and two
intermediate collision-free points P1 at t1 and P2 at t2:

- leading (first) leg: P1 with the foot entirely in front of the boundary's near face
  and its sole ``apex_clearance`` above the boundary, P2 above the landing, past o3;
- trailing (second) leg, the "bent knee directed downwards" case: P1 with the foot still
  in front of the obstacle and the knee as close to o2 as the margin allows; P2 with
  the foot already past the far face, just over the far top corner o3.

"The collision free calculations of the intermediate points are related to absolute
position of the hip" (§IV.B): we write the ankle polynomials in the hip's translating
frame, X_a(t) = X_h(t) + Σ a_i t^i (likewise Z_a), with the end conditions that make the
foot rest on the floor. The leg's reach is then a fixed disc in the polynomial's own
coordinates, while the cart-table's CoG (which waits over the stance foot, then runs)
carries the foot along; absolute polynomials had to fight that motion.

Each point is found by a small vectorised search over ankle positions and foot angles
at the hip position the first preview loop gives at that time (a coarse grid, then a
fine one around the best few), keeping configurations whose whole leg outline stays
``POINT_MARGIN`` from the boundary, with the knee within [q_min, limit], and whose
neighbouring stretches of path stay within reach (and, next to a rest end, clear).
t1 and t2 are tried from a short list (even spacing first, then spacing by the path's
chord lengths, "an equal distribution of the intermediate points" read as even progress),
and the timing whose base polynomials break the fewest constraints wins.

If the trailing leg still meets the boundary between P1 and P2, the 6th-order hip-height
variation ΔZ_h (eq. 6a) rises from and returns to zero (position, velocity and
acceleration) over the whole single support, its maximum sized so that lifting hip and
ankle together by ΔZ_h (eqs. 6b, 6c) clears the top of the boundary; the lift a sample
needs is exact because a common vertical shift keeps the joint angles.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from planner.collision import leg_segments, segments_hit_box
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
COARSE_STEP = 0.03  # m, coarse grid of the P1/P2 search (then 5 mm around the best)
GOOD_ENOUGH = 3.0  # a score the adapter fixes easily: stop trying timings
# Timings (with candidates) tried after the last one that improved the best score: the
# search then stops. Measured on the paper's case: the best leading and trailing timings
# were the first and second with candidates; the 8 tried after them cost 1.1 s of 2.1 s.
PATIENCE = 2
KEEP_SCORE = 20.0  # the first run's swing is kept below this score (its adapter copes)
ACC_SOFT = 12.0  # m/s², ankle acceleration above which a timing is penalised
ACC_WEIGHT = 5.0  # score per m/s² above ACC_SOFT (a colliding sample scores 1)
OVERSHOOT = 0.05  # m, tolerated overshoot of the path beyond its control points
REACH_USE = 0.98  # share of the q_min reach the ankle path may use next to P1/P2
CANDIDATES = 3  # P1 and P2 candidates combined per timing
DISTINCT = 0.03  # m, how far apart candidates must be
CHECK_BATCH = 16  # candidates whose chords are checked per numpy call
# The frame of the ankle polynomials: the trailing foot leaves while the hip runs over the
# front foot (hip frame: reach is a fixed disc); the leading foot lands next to the
# boundary's far face, where a world-frame descent stays where it is put.
FRAME: dict[str, float] = {"leading": 0.0, "trailing": 1.0}


@dataclass(frozen=True, eq=False)
class Chord:
    """A stretch of the ankle path between a candidate point A and a known point, in the
    hip frame: the relative ankle at sample k is w_k A_rel + (1 − w_k) other_rel."""

    hip_x: np.ndarray  # m, hip at the stretch's samples
    hip_z: np.ndarray  # m
    other: tuple[float, float]  # m, the known point: world rest point, or P1 in the frame
    w: np.ndarray  # weights of A per sample
    hip_a: tuple[float, float]  # m, the hip where A is (times the frame factor)
    frame: float  # 1: polynomials in the hip frame, 0: in the world frame
    clearance: bool  # also check the leg outline (only next to a rest end: the path
    # between P1 and P2 arcs over the obstacle, far from its chord)

    def absolute(self, ax: np.ndarray, az: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World ankle positions [candidate, sample] along the stretch."""
        w, f = self.w[None, :], self.frame
        # A is carried by the polynomials' frame; a rest end stays put in the world.
        cx = f * self.hip_x[None, :] + ax[:, None] - f * self.hip_a[0]
        cz = f * self.hip_z[None, :] + az[:, None] - f * self.hip_a[1]
        if self.clearance:  # next to a rest end: ``other`` is the world rest point
            return w * cx + (1 - w) * self.other[0], w * cz + (1 - w) * self.other[1]
        ox = f * self.hip_x[None, :] + self.other[0]
        oz = f * self.hip_z[None, :] + self.other[1]
        return w * cx + (1 - w) * ox, w * cz + (1 - w) * oz


def _smooth(s: np.ndarray) -> np.ndarray:
    # Rest-to-rest progress (a quintic): how a polynomial leaves or reaches a rest end.
    return s**3 * (10 - 15 * s + 6 * s * s)


def _chord(
    hp: HipPath,
    ta: float,
    tb: float,
    other: tuple[float, float],
    kind: str,
    hip_a: tuple[float, float],
    frame: float,
) -> Chord:
    ks = np.unique(np.linspace(hp.k(ta), hp.k(tb), 9).round().astype(int))
    s = (hp.t[ks] - ta) / (tb - ta)
    w = {"from_rest": _smooth(s), "to_rest": 1 - _smooth(s), "between": s}[kind]
    ox, oz = other
    return Chord(hp.x[ks], hp.z[ks], (ox, oz), w, hip_a, frame, kind != "between")


@dataclass(frozen=True, eq=False)
class HipPath:
    """The sampled hip trajectory a swing is planned on."""

    t: np.ndarray  # s
    x: np.ndarray  # m
    z: np.ndarray  # m

    def k(self, tk: float) -> int:
        return round((tk - float(self.t[0])) / float(self.t[1] - self.t[0]))

    def at(self, tk: float) -> tuple[float, float]:
        k = self.k(tk)
        return float(self.x[k]), float(self.z[k])

    def state(self, tk: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(position, velocity, acceleration) of x and z at a sample (central differences)."""
        k = min(max(self.k(tk), 1), self.t.size - 2)
        T = float(self.t[1] - self.t[0])
        out = []
        for y in (self.x, self.z):
            out.append(
                (
                    float(y[k]),
                    float(y[k + 1] - y[k - 1]) / (2 * T),
                    float(y[k + 1] - 2 * y[k] + y[k - 1]) / (T * T),
                )
            )
        return out[0], out[1]


@dataclass(frozen=True)
class SwingPoint:
    t: float  # s
    x: float  # m, ankle (world)
    z: float  # m, ankle (world)
    pitch: float  # rad, foot angle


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


@dataclass(eq=False)
class _Candidates:
    """A search grid's candidates after every test that does not involve the path from
    P1 (so that P2's searches for several P1 share it), with their costs."""

    ax: np.ndarray  # m
    az: np.ndarray  # m
    pitch: np.ndarray  # rad
    ok: np.ndarray  # bool
    cost: np.ndarray
    clear: dict[int, bool]  # candidate index -> its rest-end stretch is clear (memo)


@dataclass(frozen=True)
class Grid:
    """One P1/P2 search: where and for what (hashable: it keys the candidates' memo)."""

    hip: tuple[float, float]  # m, the hip at the point's time
    role: Role
    which: int  # 1: P1, 2: P2
    apex: float  # m, the leading sole's clearance above the boundary
    x_land: float  # m, the ankle's landing x
    center: tuple[float, float] | None = None  # m; None: the default for the point
    half: float = 0.35  # m, half-width of the square grid of ankle positions
    step: float = COARSE_STEP  # m

    def around(self, center: tuple[float, float], half: float) -> Grid:
        """A fine (5 mm) grid around a point."""
        return replace(self, center=center, half=half, step=0.005)


Memo = dict[Grid, _Candidates]


def _search(
    robot: RobotModel,
    b: Boundary,
    grid: Grid,
    chords: tuple[Chord, ...] = (),
    top: int = 1,
    memo: Memo | None = None,
) -> list[tuple[float, float, float]]:
    """Best (ankle x, ankle z, pitch) for P1 (which=1) or P2 (which=2), or None.

    ``chords``: the stretches of path next to the point, along which the ankle must stay
    within the leg's reach of the moving hip (a polynomial stays close to its chords);
    those next to a rest end are also checked for clearance. ``memo`` shares the grid's
    candidates between calls whose rest-end chords are the same (the caller's promise):
    only the stretch from P1 differs between them."""
    rest = tuple(ch for ch in chords if ch.clearance)
    cand = None if memo is None else memo.get(grid)
    if cand is None:
        cand = _candidates(robot, b, grid, rest)
        if memo is not None:
            memo[grid] = cand
    ok = cand.ok
    d_max = knee_reach(robot)
    for ch in chords:
        if not ch.clearance and ok.any():
            qx, qz = ch.absolute(cand.ax, cand.az)
            ok = ok & (np.hypot(qx - ch.hip_x, qz - ch.hip_z) <= REACH_USE * d_max).all(axis=1)
    AX, AZ, PI = cand.ax, cand.az, cand.pitch
    out: list[tuple[float, float, float]] = []
    order = np.argsort(np.where(ok, cand.cost, np.inf), kind="stable")[: int(ok.sum())]
    # The best candidates whose neighbouring stretches of path are clear too, checked in
    # small batches in cost order (most searches stop in the first batch).
    for i in range(0, min(order.size, 8 * CHECK_BATCH), CHECK_BATCH):
        ks = order[i : i + CHECK_BATCH]
        new = [int(k) for k in ks if int(k) not in cand.clear]
        if new:
            idx = np.asarray(new)
            for k, c in zip(
                new, _chords_clear(robot, b, rest, AX[idx], AZ[idx], PI[idx]), strict=True
            ):
                cand.clear[k] = bool(c)
        for k in ks:
            if not cand.clear[int(k)]:
                continue
            if len(out) < top and all(np.hypot(AX[k] - o[0], AZ[k] - o[1]) > DISTINCT for o in out):
                out.append((float(AX[k]), float(AZ[k]), float(PI[k])))
        if len(out) >= top:
            break
    return out


def _candidates(robot: RobotModel, b: Boundary, g: Grid, rest: tuple[Chord, ...]) -> _Candidates:
    (hx, hz), role, which, apex, x_land = g.hip, g.role, g.which, g.apex, g.x_land
    center, half, step = g.center, g.half, g.step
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
    # Cheapest tests first, each on the survivors of the last: reach, the foot outline
    # (before / past the boundary, above the floor), the path's reach, then the leg.
    d = np.hypot(AX - hx, AZ - hz)
    ok = (d <= d_max) & (d > 0.05)
    AX, AZ, PI = AX[ok], AZ[ok], PI[ok]
    c, sn = np.cos(PI)[:, None], np.sin(PI)[:, None]
    fx = AX[:, None] + c * foot[None, :, 0] - sn * foot[None, :, 1]
    fz = AZ[:, None] + sn * foot[None, :, 0] + c * foot[None, :, 1]
    f_lo, f_hi, f_bottom = fx.min(axis=1), fx.max(axis=1), fz.min(axis=1)
    ok = f_bottom >= FLOOR_CLEARANCE
    if which == 1:
        ok &= f_hi <= b.x0 - POINT_MARGIN
    elif role == "leading":  # high above the top: the ankle past the far face is enough
        ok &= AX >= b.x1
    else:  # past the far face, or above the top and over the landing side of o3
        ok &= (f_lo >= b.x1 + POINT_MARGIN) | ((f_lo > b.x1) & (f_bottom >= b.top + POINT_MARGIN))
    if role == "leading":
        ok &= f_bottom >= b.top + apex
    AX, AZ, PI = AX[ok], AZ[ok], PI[ok]
    for ch in rest:
        qx, qz = ch.absolute(AX, AZ)
        ok = (np.hypot(qx - ch.hip_x, qz - ch.hip_z) <= REACH_USE * d_max).all(axis=1)
        AX, AZ, PI = AX[ok], AZ[ok], PI[ok]
    if AX.size == 0:
        e = np.zeros(0)
        return _Candidates(e, e, e, np.zeros(0, dtype=bool), e, {})
    leg = leg_ik(robot, hx, hz, AX, AZ, PI, clip=True)
    knee = leg.thigh - leg.shank
    ok = knee <= robot.joint_limits.knee[1]
    s = leg_segments(robot, np.full(AX.shape, hx), np.full(AX.shape, hz), leg)
    # POINT_MARGIN from the boundary = out of the boundary grown by it (a cheaper test
    # than distances; the grown box's corners are square, a little conservative).
    m = POINT_MARGIN
    grown = Boundary(b.x0 - m, b.x1 + m, b.top + m)
    ok &= ~segments_hit_box(s.p, s.q, grown).any(axis=-1)
    if role == "leading":
        # P2 right above the landing: the foot then comes straight down.
        tx = b.x0 - robot.foot.toe - POINT_MARGIN if which == 1 else x_land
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
    return _Candidates(AX, AZ, PI, ok, cost, {})


def _chords_clear(
    robot: RobotModel,
    b: Boundary,
    chords: tuple[Chord, ...],
    ax: np.ndarray,
    az: np.ndarray,
    pitch: np.ndarray,
) -> np.ndarray:
    """True per candidate where the leg stays out of the boundary along every chord."""
    ok = np.ones(ax.shape, dtype=bool)
    for ch in chords:
        if not ch.clearance:
            continue
        w = ch.w[None, :]
        qx, qz = ch.absolute(ax, az)
        hx = np.broadcast_to(ch.hip_x[None, :], qx.shape)
        hz = np.broadcast_to(ch.hip_z[None, :], qx.shape)
        leg = leg_ik(robot, hx, hz, qx, qz, w * pitch[:, None], clip=True)
        s = leg_segments(robot, hx, hz, leg)
        ok &= ~segments_hit_box(s.p, s.q, b).any(axis=-1).any(axis=-1)
    return ok


def plan_swing(
    robot: RobotModel,
    b: Boundary,
    step: Step,
    role: Role,
    hp: HipPath,
    apex: float,
    previous: Swing | None = None,
) -> Swing | None:
    """P1, P2 and the eq. 5 polynomials for one crossing swing (None if no P1/P2 exists).

    ``previous`` (the first run's swing) is kept when it still works on the new hip:
    the second loop compensated exactly that motion (§IV.D); else its timing and points
    are tried first."""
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
        pairs = _points(robot, b, step, role, hp, apex, fracs, previous, fr)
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


def _points(
    robot: RobotModel,
    b: Boundary,
    step: Step,
    role: Role,
    hp: HipPath,
    apex: float,
    fracs: tuple[float, float],
    previous: Swing | None,
    f: float,
) -> list[tuple[SwingPoint, SwingPoint]]:
    """Candidate (P1, P2) pairs at these times (P2's search depends on P1 via its chord)."""
    za = robot.ankle_height
    span = step.t_land - step.t_lift
    t1 = float(hp.t[hp.k(step.t_lift + fracs[0] * span)])
    t2 = float(hp.t[hp.k(step.t_lift + fracs[1] * span)])
    h1, h2 = hp.at(t1), hp.at(t2)
    r0 = (step.x_from, za)  # rest ends, in the world
    r3 = (step.x_to, za)
    prev1 = None if previous is None else previous.p1
    prev2 = None if previous is None else previous.p2
    pairs = []
    chords1 = (_chord(hp, step.t_lift, t1, r0, "from_rest", h1, f),)
    to_rest = _chord(hp, t2, step.t_land, r3, "to_rest", h2, f)
    memo: Memo = {}  # P2's searches differ between P1s only by the stretch from P1
    for c1 in _point(robot, b, h1, role, 1, apex, prev1, step.x_to, chords1):
        p1 = SwingPoint(t1, *c1)
        r1 = (p1.x - f * h1[0], p1.z - f * h1[1])
        chords2 = (_chord(hp, t1, t2, r1, "between", h2, f), to_rest)
        for c2 in _point(robot, b, h2, role, 2, apex, prev2, step.x_to, chords2, memo):
            pairs.append((p1, SwingPoint(t2, *c2)))
    return pairs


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
    s = leg_segments(robot, hx, hz, leg)
    hits = segments_hit_box(s.p, s.q, b).any(axis=-1)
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
    memo: Memo | None = None,
) -> list[tuple[float, float, float]]:
    """Candidates, best first: a narrow search around the previous point, then the
    best few of a coarse search, each refined by a fine one."""
    g = Grid(hip, role, which, apex, x_land)
    out = []
    if prev is not None:
        out += _search(robot, b, g.around((prev.x, prev.z), 0.03), chords, memo=memo)
    for c in _search(robot, b, g, chords, top=CANDIDATES, memo=memo):
        out += _search(robot, b, g.around(c[:2], 0.025), chords, memo=memo) or [c]
    return out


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
