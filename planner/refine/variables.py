"""Decision variables of the step-over NLP: correction control points and separating lines.

Coordinates, nine per instant (the plan's own inputs to the leg inverse kinematics),
    y = (hip x, hip z, trunk pitch, ankle x, ankle z, foot angle of the first leg,
         ankle x, ankle z, foot angle of the second leg)          (m, m, rad, ...),
and the refined motion is y_plan(t) + δ(t), δ a quartic B-spline per coordinate
(:mod:`planner.refine.grid`). Leg angles follow from y by the planner's own inverse
kinematics (:func:`planner.kinematics.leg_ik`, evaluated on CasADi symbols), as in the
plan itself (:func:`planner.motion.legs`).

Free control points: for hip and trunk all but the DEGREE at each end (those are 0: the
motion joins the analytic plan up to the jerk); for a leg's ankle and foot only those
whose whole basis support lies inside one of that leg's swings. Every other one is 0, so
a stance foot is *exactly* where the plan puts it — on its foothold, flat — at every
instant, with no constraint (and the swing foot lands where and as the plan lands it).
Legs are numbered first/second (not left/right), so one structure serves both
``first_leg`` choices.

Separating lines (clearance, see :mod:`planner.refine.constraints`): per clearance slot
(a node and one convex part of a leg piece) a normal (n_x, n_z) bounded to the unit disc
and an offset b, three variables.

Lifted corrections (see :mod:`planner.refine.formulation`): the correction of every
coordinate that can move at every sample a row reads, tied to the control points by
linear equality rows; last in the decision vector.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.refine.grid import DEGREE, Grid, Window, clearance_spans

N_COORD = 9
COORDS = (
    "hip_x",
    "hip_z",
    "trunk",
    "ankle_x1",
    "ankle_z1",
    "foot1",
    "ankle_x2",
    "ankle_z2",
    "foot2",
)
PIECES = ("thigh", "shank", "foot")
TOL = 1e-9  # s, time comparisons on the grid


def leg_coords(leg: int) -> tuple[int, int, int]:
    """Indices of (ankle x, ankle z, foot angle) of leg 0 (first) or 1 (second)."""
    return (3, 4, 5) if leg == 0 else (6, 7, 8)


def swinging(window: Window, leg: int, t: np.ndarray) -> np.ndarray:
    """True where ``leg`` swings at local times t (open intervals)."""
    out = np.zeros(np.shape(t), dtype=bool)
    for p in window.phases:
        if p.swing == leg:
            out |= (t > p.start + TOL) & (t < p.end - TOL)
    return out


@dataclass(frozen=True)
class Slot:
    """One clearance slot: separating line between a leg piece and the boundary."""

    node: int  # index into Grid.nodes
    leg: int  # 0 first, 1 second
    piece: int  # index into PIECES
    part: int = 0  # convex part of the piece (planner.refine.constraints.convex_parts)


@dataclass(frozen=True)
class Layout:
    """Where each unknown sits in the decision vector."""

    n_ctrl: int
    free: tuple[np.ndarray, ...]  # per coordinate: indices of its free control points
    slots: tuple[Slot, ...]
    n_lift: int = 0  # lifted corrections at the samples the rows read (see formulation)

    @property
    def n_motion(self) -> int:
        return int(sum(len(f) for f in self.free))

    @property
    def n_x(self) -> int:
        return self.n_motion + 3 * len(self.slots) + self.n_lift

    @property
    def sep_slice(self) -> slice:
        return slice(self.n_motion, self.n_motion + 3 * len(self.slots))

    @property
    def lift_slice(self) -> slice:
        return slice(self.n_x - self.n_lift, self.n_x)

    def offsets(self) -> list[int]:
        """Start of each coordinate's free block."""
        out, k = [], 0
        for f in self.free:
            out.append(k)
            k += len(f)
        return out

    def scatter(self) -> np.ndarray:
        """(9 n_ctrl, n_motion) 0/1 matrix: column-major control points from the vector."""
        S = np.zeros((N_COORD * self.n_ctrl, self.n_motion))
        for k, (f, o) in enumerate(zip(self.free, self.offsets(), strict=True)):
            S[f + k * self.n_ctrl, o + np.arange(len(f))] = 1.0
        return S

    def pack(self, ctrl: np.ndarray, sep: np.ndarray, lift: np.ndarray | None = None) -> np.ndarray:
        """Decision vector from control points (n_ctrl, 9), lines (n_slots, 3) and the
        lifted corrections (0, those of a zero correction, when not given)."""
        parts = [ctrl[f, k] for k, f in enumerate(self.free)]
        parts.append(np.asarray(sep, dtype=float).reshape(-1))
        parts.append(np.zeros(self.n_lift) if lift is None else np.asarray(lift, dtype=float))
        return np.concatenate(parts)

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Control points (n_ctrl, 9; fixed ones 0) and the lines (n_slots, 3)."""
        ctrl = np.zeros((self.n_ctrl, N_COORD))
        for k, (f, o) in enumerate(zip(self.free, self.offsets(), strict=True)):
            ctrl[f, k] = x[o : o + len(f)]
        return ctrl, np.asarray(x[self.sep_slice]).reshape(-1, 3)


def layout_for(window: Window, grid: Grid, parts: tuple[int, ...] = (1, 1, 1)) -> Layout:
    """``parts``: convex parts of each piece (thigh, shank, foot), one slot each."""
    n = grid.n_ctrl
    inner = np.arange(DEGREE, n - DEGREE)
    j = np.arange(n)
    span = np.stack([grid.knots[j], grid.knots[j + DEGREE + 1]], axis=1)
    free: list[np.ndarray] = [inner, inner, inner]
    for leg in (0, 1):
        ok = np.zeros(n, dtype=bool)
        for p in window.phases:
            if p.swing == leg:
                ok |= (span[:, 0] >= p.start - TOL) & (span[:, 1] <= p.end + TOL)
        leg_free = inner[ok[inner]]
        free += [leg_free, leg_free, leg_free]
    return Layout(n, tuple(free), clearance_slots(window, grid, parts))


def clearance_slots(
    window: Window, grid: Grid, parts: tuple[int, ...] = (1, 1, 1)
) -> tuple[Slot, ...]:
    """A slot per clearance span of :func:`planner.refine.grid.clearance_spans` and node
    in it, for a shank at any time and for a foot while it swings (a stance foot does
    not move). Thighs never come near (see :data:`planner.refine.grid.CLEARANCE_SPANS`);
    every piece is still checked at every 5 ms sample by the plan's verification."""
    t = grid.node_t
    out: set[tuple[int, int, int]] = set()
    for leg, piece, a, b in clearance_spans(window):
        inside = (t >= a - TOL) & (t <= b + TOL)
        if piece == 2:
            inside &= swinging(window, leg, t)
        # Only the nodes the grid put there for clearance (not every ZMP node).
        step = max(1, round(grid.clear_spacing / grid.sample_time))
        k = grid.nodes
        first, last = int(np.ceil(a / grid.sample_time - 1e-9)), int(b / grid.sample_time + 1e-9)
        on = (k % step == 0) | (k == first) | (k == last)
        for e in np.flatnonzero(inside & on):
            out.add((int(e), leg, piece))
    return tuple(
        Slot(e, leg, piece, part) for e, leg, piece in sorted(out) for part in range(parts[piece])
    )
