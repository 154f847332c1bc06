"""P1 and P2: the collision-free intermediate points of a crossing swing (paper §IV.B).

Each point is found by a small vectorised search over ankle positions and foot angles
at the hip position the current hip motion gives at that time (a coarse grid, then a
fine one around the best few), keeping configurations whose whole leg outline stays
``POINT_MARGIN`` from the safety boundary, with the knee within [q_min, limit], and whose
neighbouring stretches of path (:class:`Chord`) stay within reach and, next to a rest
end, clear:

- leading (first) leg: P1 with the foot entirely in front of the boundary's near face
  and its sole ``apex_clearance`` above the boundary, P2 above the landing, past o3;
- trailing (second) leg, the "bent knee directed downwards" case: P1 with the foot still
  in front of the obstacle and the knee as close to o2 as the margin allows; P2 with
  the foot already past the far face, just over the far top corner o3.

When the request enforces the hip's range (``Grid.hip_range``), only points with the hip
(trunk upright) within it are kept. A search's grid, tests and costs depend on P1 only
through the reach along the stretch from P1, so the P2 searches of several P1 candidates
share their candidates (a memo).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from planner.chain.feasibility import knee_reach
from planner.chain.footholds import Step
from planner.robot.collision import Boundary, leg_hits_box
from planner.robot.kinematics import leg_ik
from planner.robot.limits import thigh_excess
from planner.robot.model import RobotModel

Role = Literal["leading", "trailing"]

PITCHES = np.radians([-30.0, -15.0, 0.0, 15.0])  # rad, candidate foot angles at P1/P2
POINT_MARGIN = 0.015  # m, P1/P2 distance from the safety boundary
FLOOR_CLEARANCE = 0.01  # m, lowest foot point above the floor at P1/P2
COARSE_STEP = 0.03  # m, coarse grid of the P1/P2 search (then 5 mm around the best)
REACH_USE = 0.98  # share of the q_min reach the ankle path may use next to P1/P2
CANDIDATES = 3  # P1 and P2 candidates combined per timing
DISTINCT = 0.03  # m, how far apart candidates must be
CHECK_BATCH = 16  # candidates whose chords are checked per numpy call
NARROW = 0.03  # m, half-width of the fine grid around an earlier run's point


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
        """World ankle positions [sample, candidate] along the stretch (samples first:
        the tests reduce over the few samples, a fast row reduction in numpy)."""
        w, f = self.w[:, None], self.frame
        hx, hz = self.hip_x[:, None], self.hip_z[:, None]
        # A is carried by the polynomials' frame; a rest end stays put in the world.
        cx = f * hx + ax - f * self.hip_a[0]
        cz = f * hz + az - f * self.hip_a[1]
        if self.clearance:  # next to a rest end: ``other`` is the world rest point
            return w * cx + (1 - w) * self.other[0], w * cz + (1 - w) * self.other[1]
        ox = f * hx + self.other[0]
        oz = f * hz + self.other[1]
        return w * cx + (1 - w) * ox, w * cz + (1 - w) * oz

    def within_reach(self, ax: np.ndarray, az: np.ndarray, reach: float) -> np.ndarray:
        """True per candidate whose ankle stays within ``reach`` of the hip all along."""
        qx, qz = self.absolute(ax, az)
        return (np.hypot(qx - self.hip_x[:, None], qz - self.hip_z[:, None]) <= reach).all(axis=0)


def rest_to_rest(s: np.ndarray) -> np.ndarray:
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
    w = {"from_rest": rest_to_rest(s), "to_rest": 1 - rest_to_rest(s), "between": s}[kind]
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
    hip_range: bool = False  # keep the hip (trunk upright) within the robot's range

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
    cand = _memo_candidates(robot, b, grid, rest, memo)
    ok = cand.ok
    d_max = knee_reach(robot)
    for ch in chords:
        if not ch.clearance and ok.any():  # only the candidates still in the running
            idx = np.flatnonzero(ok)
            ok = np.zeros(ok.shape, dtype=bool)
            ok[idx] = ch.within_reach(cand.ax[idx], cand.az[idx], REACH_USE * d_max)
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


def _memo_candidates(
    robot: RobotModel, b: Boundary, grid: Grid, rest: tuple[Chord, ...], memo: Memo | None
) -> _Candidates:
    """The grid's candidates, from the memo when it holds them."""
    cand = None if memo is None else memo.get(grid)
    if cand is None:
        cand = _candidates(robot, b, grid, rest)
        if memo is not None:
            memo[grid] = cand
    return cand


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
    # The grid's (x, z, pitch) triples in meshgrid's "ij" order, without its broadcasting.
    AX = np.repeat(gx, gz.size * PITCHES.size)
    AZ = np.tile(np.repeat(gz, PITCHES.size), gx.size)
    PI = np.tile(PITCHES, gx.size * gz.size)
    # Cheapest tests first, each on the survivors of the last: reach, the foot outline
    # (before / past the boundary, above the floor), the path's reach, then the leg.
    d = np.hypot(AX - hx, AZ - hz)
    ok = (d <= d_max) & (d > 0.05)
    AX, AZ, PI = AX[ok], AZ[ok], PI[ok]
    # The foot outline as [point, candidate]: the extremes are then reductions over
    # rows, which numpy does several times faster than over a short last axis.
    c, sn = np.cos(PI), np.sin(PI)
    fx = AX + c * foot[:, 0, None] - sn * foot[:, 1, None]
    fz = AZ + sn * foot[:, 0, None] + c * foot[:, 1, None]
    f_lo, f_hi, f_bottom = fx.min(axis=0), fx.max(axis=0), fz.min(axis=0)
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
        ok = ch.within_reach(AX, AZ, REACH_USE * d_max)
        AX, AZ, PI = AX[ok], AZ[ok], PI[ok]
    if AX.size == 0:
        e = np.zeros(0)
        return _Candidates(e, e, e, np.zeros(0, dtype=bool), e, {})
    leg = leg_ik(robot, hx, hz, AX, AZ, PI, clip=True)
    knee = leg.thigh - leg.shank
    ok = knee <= robot.joint_limits.knee[1]
    if g.hip_range:  # the trunk upright
        ok &= thigh_excess(robot, 0.0, leg.thigh) == 0.0
    # POINT_MARGIN from the boundary = out of the boundary grown by it (a cheaper test
    # than distances; the grown box's corners are square, a little conservative).
    m = POINT_MARGIN
    grown = Boundary(b.x0 - m, b.x1 + m, b.top + m)
    ok &= ~leg_hits_box(robot, hx, hz, leg, grown)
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
        qx, qz = ch.absolute(ax, az)  # [sample, candidate]
        hx = np.broadcast_to(ch.hip_x[:, None], qx.shape)
        hz = np.broadcast_to(ch.hip_z[:, None], qx.shape)
        leg = leg_ik(robot, hx, hz, qx, qz, ch.w[:, None] * pitch, clip=True)
        ok &= ~leg_hits_box(robot, hx, hz, leg, b).any(axis=0)
    return ok


def candidate_pairs(
    robot: RobotModel,
    b: Boundary,
    step: Step,
    role: Role,
    hp: HipPath,
    apex: float,
    fracs: tuple[float, float],
    previous: tuple[SwingPoint, SwingPoint] | None,
    f: float,
    hip_range: bool = False,
) -> list[tuple[SwingPoint, SwingPoint]]:
    """Candidate (P1, P2) pairs at these fractions of the swing (P2's search depends on
    P1 via its chord), best first; ``previous``: an earlier run's points, searched
    around first. ``f``: the polynomials' frame (1 hip, 0 world). ``hip_range``: only
    points with the hip within its range."""
    za = robot.ankle_height
    span = step.t_land - step.t_lift
    t1 = float(hp.t[hp.k(step.t_lift + fracs[0] * span)])
    t2 = float(hp.t[hp.k(step.t_lift + fracs[1] * span)])
    h1, h2 = hp.at(t1), hp.at(t2)
    r0 = (step.x_from, za)  # rest ends, in the world
    r3 = (step.x_to, za)
    prev1, prev2 = (None, None) if previous is None else previous
    pairs = []
    chords1 = (_chord(hp, step.t_lift, t1, r0, "from_rest", h1, f),)
    to_rest = _chord(hp, t2, step.t_land, r3, "to_rest", h2, f)
    memo: Memo = {}  # P2's searches differ between P1s only by the stretch from P1
    g1 = Grid(h1, role, 1, apex, step.x_to, hip_range=hip_range)
    g2 = Grid(h2, role, 2, apex, step.x_to, hip_range=hip_range)
    checked = False
    for c1 in _point(robot, b, g1, prev1, chords1):
        if not checked:  # once there is a P1: is there any P2, whatever the P1?
            if not _has_candidates(robot, b, g2, prev2, to_rest, memo):
                return []  # no: the rest of P1's search would be wasted
            checked = True
        p1 = SwingPoint(t1, *c1)
        r1 = (p1.x - f * h1[0], p1.z - f * h1[1])
        chords2 = (_chord(hp, t1, t2, r1, "between", h2, f), to_rest)
        for c2 in _point(robot, b, g2, prev2, chords2, memo):
            pairs.append((p1, SwingPoint(t2, *c2)))
    return pairs


def _point(
    robot: RobotModel,
    b: Boundary,
    coarse: Grid,
    prev: SwingPoint | None,
    chords: tuple[Chord, ...],
    memo: Memo | None = None,
) -> Iterator[tuple[float, float, float]]:
    """Candidates, best first: a narrow search around the previous point, then the
    best few of the ``coarse`` search, each refined by a fine one (lazily: a caller that
    stops early saves the later searches)."""
    *narrow, g = _first_grids(coarse, prev)
    for gn in narrow:
        yield from _search(robot, b, gn, chords, memo=memo)
    for c in _search(robot, b, g, chords, top=CANDIDATES, memo=memo):
        yield from _search(robot, b, g.around(c[:2], 0.025), chords, memo=memo) or [c]


def _first_grids(g: Grid, prev: SwingPoint | None) -> list[Grid]:
    """The grids a point's search starts with, whatever came before it: narrow around
    the earlier run's point (if any), then the coarse one ``g``."""
    return [g] if prev is None else [g.around((prev.x, prev.z), NARROW), g]


def _has_candidates(
    robot: RobotModel,
    b: Boundary,
    coarse: Grid,
    prev: SwingPoint | None,
    to_rest: Chord,
    memo: Memo,
) -> bool:
    """Whether P2's grids that do not depend on P1 (around the earlier run's P2, and the
    coarse one) hold any candidate before the stretch from P1 is tested: if not, P2's
    search finds nothing for any P1 (its fine grids centre on the coarse results). The
    grids' candidates stay in the memo for the searches."""
    grids = _first_grids(coarse, prev)
    return any(_memo_candidates(robot, b, gk, (to_rest,), memo).ok.any() for gk in grids)
