"""Decision variables of the step-over NLP: spline control points and separating lines.

Configuration: the 7-link model's own coordinates, nine per instant,
    q = (hip x, hip z, trunk pitch, thigh, shank, foot angle of the first leg,
         thigh, shank, foot angle of the second leg)     (absolute link angles, rad),
each a cubic B-spline (:mod:`planner.refine.grid`). Link poses, CoMs and outline points
are sums of sines and cosines of these, so the NLP's derivatives stay small (the leg
inverse kinematics, with its arccosines, would make the exact Hessian about 50 times
larger: measured); knee ≥ q_min and the joint limits are linear in them.

Stance feet are held by constraints (:mod:`planner.refine.constraints`): the ankle's
forward kinematics equals the foothold at every breakpoint of the foot's support, and
the foot angle is exactly 0 there because every control point whose basis touches a
support phase of that foot is fixed to 0 (a B-spline is constant where its four
shaping control points are). Holding the ankle at the breakpoints only (not also at the
midpoints) leaves the hip free — n + 1 conditions on n + 3 control points per angle —
and the residual slip between breakpoints is micrometres (interpolation error of order
h⁴); the output puts the stance ankle exactly on its foothold and solves the leg again.

Free control points: for hip, trunk, thighs and shanks all but the three at each end
(fixed by position, velocity and acceleration of the analytic plan at the window's
ends); for a foot angle only those whose whole basis support lies inside one of that
foot's swings. Legs are numbered first/second (not left/right), so one structure serves
both ``first_leg`` choices.

Separating lines (clearance, see :mod:`planner.refine.constraints`): per clearance slot
(an evaluation time and one leg piece) a normal (n_x, n_z) bounded to the unit disc and an
offset b, three variables.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.refine.grid import DEGREE, Grid, Window

N_COORD = 9
COORDS = ("hip_x", "hip_z", "trunk", "thigh1", "shank1", "foot1", "thigh2", "shank2", "foot2")
PIECES = ("thigh", "shank", "foot")
TOL = 1e-9  # s, time comparisons on the grid


def leg_coords(leg: int) -> tuple[int, int, int]:
    """Indices of (thigh, shank, foot) angles of leg 0 (first) or 1 (second)."""
    return (3, 4, 5) if leg == 0 else (6, 7, 8)


def swinging(window: Window, leg: int, t: np.ndarray, closed: bool = False) -> np.ndarray:
    """True where ``leg`` swings at local times t (open intervals unless ``closed``)."""
    out = np.zeros(np.shape(t), dtype=bool)
    for p in window.phases:
        if p.swing == leg:
            if closed:
                out |= (t >= p.start - TOL) & (t <= p.end + TOL)
            else:
                out |= (t > p.start + TOL) & (t < p.end - TOL)
    return out


@dataclass(frozen=True)
class Slot:
    """One clearance slot: separating line between a leg piece and the boundary."""

    node: int  # index into Grid.eval_t
    leg: int  # 0 first, 1 second
    piece: int  # index into PIECES


@dataclass(frozen=True)
class Layout:
    """Where each unknown sits in the decision vector."""

    n_ctrl: int
    free: tuple[np.ndarray, ...]  # per coordinate: indices of its free control points
    slots: tuple[Slot, ...]

    @property
    def n_motion(self) -> int:
        return int(sum(len(f) for f in self.free))

    @property
    def n_x(self) -> int:
        return self.n_motion + 3 * len(self.slots)

    @property
    def sep_slice(self) -> slice:
        return slice(self.n_motion, self.n_motion + 3 * len(self.slots))

    def offsets(self) -> list[int]:
        """Start of each coordinate's free block."""
        out, k = [], 0
        for f in self.free:
            out.append(k)
            k += len(f)
        return out

    def pack(self, ctrl: np.ndarray, sep: np.ndarray) -> np.ndarray:
        """Decision vector from full control points (n_ctrl, 9) and lines (n_slots, 3)."""
        parts = [ctrl[f, k] for k, f in enumerate(self.free)]
        parts.append(np.asarray(sep, dtype=float).reshape(-1))
        return np.concatenate(parts)

    def unpack(self, x: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Full control points (fixed ones from ``base``) and the lines from a vector."""
        ctrl = np.array(base, dtype=float, copy=True)
        for k, (f, o) in enumerate(zip(self.free, self.offsets(), strict=True)):
            ctrl[f, k] = x[o : o + len(f)]
        return ctrl, np.asarray(x[self.sep_slice]).reshape(-1, 3)


def layout_for(window: Window, grid: Grid) -> Layout:
    n = grid.n_ctrl
    inner = np.arange(DEGREE, n - DEGREE)
    span = grid.support_of_ctrl()
    free: list[np.ndarray] = [inner, inner, inner]
    for leg in (0, 1):
        ok = np.zeros(n, dtype=bool)
        for p in window.phases:
            if p.swing == leg:
                ok |= (span[:, 0] >= p.start - TOL) & (span[:, 1] <= p.end + TOL)
        free += [inner, inner, inner[ok[inner]]]
    return Layout(n, tuple(free), clearance_slots(window, grid))


def clearance_slots(window: Window, grid: Grid) -> tuple[Slot, ...]:
    """Both shanks, and the foot of a swinging leg: at every evaluation time of the two
    crossing steps and the double supports, at the breakpoints only in the step before
    and the step after (the legs are 3 cm or more from the boundary there but for the
    foot landing next to it or lifting off beside it, where the graded breakpoints are
    10 to 30 ms apart).

    Left out, by measurement on every feasible obstacle of the test grid: the thighs (at
    least 12 cm from the boundary in all of them: the knee is the lowest thigh point and
    the shank's l1..l7 outline surrounds it) and a stance foot (it cannot move, its
    clearance is fixed by the footholds). Both are still checked at every 5 ms sample
    by the plan's verification; a refined motion that failed it would not be returned."""
    out = []
    on_break = np.isin(grid.eval_t, grid.breaks)
    outer = [p for i, p in enumerate(window.phases) if i in (0, len(window.phases) - 1)]
    for e, t in enumerate(grid.eval_t):
        if not grid.primary[e]:
            continue
        if not on_break[e] and any(p.start < t < p.end for p in outer):
            continue
        for leg in (0, 1):
            out.append(Slot(e, leg, 1))
            if swinging(window, leg, np.asarray(t)):
                out.append(Slot(e, leg, 2))
    return tuple(out)
