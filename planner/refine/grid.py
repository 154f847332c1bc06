"""The refinement window and its time grid: a cubic B-spline on knots aligned with the gait.

Window: from the lift-off of the step before the obstacle (kind ``before``) to the
touch-down of the step after it (``after``): four slow single supports (the second leg
to the rear foothold, the first leg over, the second leg over, the first leg beyond)
and the three short double supports between them. Outside it the analytic plan is kept.

Grid: every coordinate of the motion is a cubic B-spline (C², so the ZMP, which needs
accelerations, is continuous) whose breakpoints include every support switch; each
single support is cut into equal intervals of about ``ss_interval`` (40 ms by default:
the 5 ms samples of the plan would give 1224 nodes, 40 ms keeps the NLP small enough to
solve in well under a second while a swing still has ~37 intervals to shape the leg
around the obstacle), each double support is one interval (it lasts 40 ms). The node
values are the spline's control points, not samples of the motion: the curve between
nodes is then the exact cubic the constraints were evaluated on, so constraints posed
at the knots and at the interval midpoints hold at the 5 ms samples up to the small
margins chosen in :mod:`planner.refine.constraints` (cubic interpolation of node
values, by contrast, broke them between nodes).

The extended knot vector repeats the first and last interval three times beyond the
window, so that position, velocity and acceleration at each end involve only the three
outermost control points: matching the analytic plan there fixes those points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline

from planner.footholds import Gait, Step

DEGREE = 4  # quartic: C³, see the module docstring
WINDOW_KINDS = ("before", "first_over", "second_over", "after")
# Which leg swings in each window step: the step before and the second crossing move the
# second (trailing) leg, the first crossing and the step after move the first leg.
SWING_LEG = {"before": 1, "first_over": 0, "second_over": 1, "after": 0}


@dataclass(frozen=True)
class Phase:
    """One support phase of the window (local time, from the window start)."""

    start: float  # s
    end: float  # s
    swing: int | None  # 0 first leg, 1 second leg, None: double support
    intervals: tuple[float, ...]  # s, lengths of the spline intervals in the phase


@dataclass(frozen=True)
class GridOptions:
    crossing_interval: float = 0.04  # s, interior intervals of the two crossing swings
    step_interval: float = 0.08  # s, interior intervals of the step before and after
    ends: tuple[float, ...] = (0.01, 0.02, 0.03)  # s, graded intervals at each support end
    ds_intervals: int = 4  # spline intervals per double support


@dataclass(frozen=True)
class Window:
    """Where the window lies in a plan (absolute times) and its phases."""

    t0: float  # s, window start (lift-off of the step before)
    t1: float  # s, window end (touch-down of the step after)
    phases: tuple[Phase, ...]

    @property
    def duration(self) -> float:  # s
        return self.t1 - self.t0

    def structure(self) -> tuple[tuple[float, float, int | None, int], ...]:
        """What fixes the NLP's shape (durations rounded to the microsecond)."""
        return tuple(
            (round(p.start, 6), round(p.end, 6), p.swing, tuple(round(h, 6) for h in p.intervals))
            for p in self.phases
        )


def window_steps(gait: Gait) -> tuple[Step, ...]:
    """The four window steps in order; ValueError when the gait has no such sequence."""
    by_kind = {s.kind: s for s in gait.steps}
    try:
        steps = tuple(by_kind[k] for k in WINDOW_KINDS)
    except KeyError as exc:
        raise ValueError(f"the gait has no {exc.args[0]!r} step") from None
    return steps


def window_for(gait: Gait, opts: GridOptions) -> Window:
    steps = window_steps(gait)
    t0 = steps[0].t_lift
    durations = []
    for i, s in enumerate(steps):
        if i > 0:
            durations.append((s.t_lift - steps[i - 1].t_land, None, s.kind))
        durations.append((s.t_land - s.t_lift, SWING_LEG[s.kind], s.kind))
    return Window(t0, steps[-1].t_land, phases_for(durations, opts))


def phases_for(
    durations: list[tuple[float, int | None, str]], opts: GridOptions
) -> tuple[Phase, ...]:
    """Phases with their intervals from (duration, swinging leg, step kind) in order."""
    t, out = 0.0, []
    for d, swing, kind in durations:
        out.append(Phase(t, t + d, swing, intervals_for(d, swing, kind, opts)))
        t += d
    return tuple(out)


def intervals_for(d: float, swing: int | None, kind: str, opts: GridOptions) -> tuple[float, ...]:
    """Interval lengths of one phase: a double support in ``ds_intervals`` equal parts;
    a single support graded — ``ends`` at both ends (the ZMP crosses the double support in
    40 ms, which a smooth spline can only follow with short intervals next to it), equal
    intervals of about the target length in between."""
    if swing is None:
        return tuple([d / opts.ds_intervals] * opts.ds_intervals)
    h = opts.crossing_interval if kind in ("first_over", "second_over") else opts.step_interval
    ends = list(opts.ends)
    inner = d - 2 * sum(ends)
    if inner <= 0:
        ends, inner = [], d
    n = max(2, math.ceil(inner / h - 1e-9))
    return tuple(ends + [inner / n] * n + ends[::-1])


@dataclass(frozen=True)
class Grid:
    """Breakpoints, the extended knot vector and basis matrices (local time)."""

    breaks: np.ndarray  # s, n + 1 breakpoints from 0 to the window length
    knots: np.ndarray  # s, extended knot vector (n + 1 + 2 DEGREE knots)
    eval_t: np.ndarray  # s, where constraints are posed: breakpoints and midpoints
    n_ctrl: int  # control points per coordinate (n + DEGREE)

    @property
    def n_intervals(self) -> int:
        return len(self.breaks) - 1

    def basis(self, t: np.ndarray, deriv: int = 0) -> np.ndarray:
        """Matrix B with B @ c = the spline's ``deriv``-th derivative at times ``t``."""
        eye = np.eye(self.n_ctrl)
        spl = BSpline(self.knots, eye, DEGREE, extrapolate=False)
        out = spl(np.asarray(t, dtype=float), nu=deriv)
        # The window's last point belongs to the last interval (scipy's half-open pieces).
        end = np.isclose(t, self.breaks[-1])
        if np.any(end):
            out[end] = spl(np.full(int(end.sum()), self.breaks[-1] - 1e-12), nu=deriv)
        return np.nan_to_num(out)

    def support_of_ctrl(self) -> np.ndarray:
        """(n_ctrl, 2) local time span on which each control point's basis is non-zero."""
        j = np.arange(self.n_ctrl)
        return np.stack([self.knots[j], self.knots[j + DEGREE + 1]], axis=1)


def grid_for(window: Window) -> Grid:
    pieces = [0.0]
    for p in window.phases:
        pieces += [*(p.start + np.cumsum(p.intervals)[:-1]), p.end]
    breaks = np.asarray(pieces)
    h0, h1 = breaks[1] - breaks[0], breaks[-1] - breaks[-2]
    knots = np.concatenate(
        [
            breaks[0] - h0 * np.arange(DEGREE, 0, -1),
            breaks,
            breaks[-1] + h1 * np.arange(1, DEGREE + 1),
        ]
    )
    mids = 0.5 * (breaks[1:] + breaks[:-1])
    eval_t = np.sort(np.concatenate([breaks, mids]))
    return Grid(breaks, knots, eval_t, len(breaks) + DEGREE - 1)


def end_matrices(grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """DEGREE x DEGREE maps from the outermost control points to the derivatives 0 ..
    DEGREE − 1 (position, velocity, acceleration, jerk) at the window start and end."""
    t = np.array([grid.breaks[0], grid.breaks[-1]])
    rows = np.stack([grid.basis(t, d) for d in range(DEGREE)], axis=1)
    return rows[0][:, :DEGREE], rows[1][:, -DEGREE:]
