"""The refinement window and its time grid: a quartic B-spline on knots aligned with the gait.

Window: from the lift-off of the step before the obstacle (kind ``before``) to the
touch-down of the step after it (``after``): four slow single supports (the second leg
to the rear foothold, the first leg over, the second leg over, the first leg beyond)
and the three short double supports between them. Outside it the analytic plan is kept.

Grid: every coordinate is a B-spline whose node values are its control points (not
samples: the curve between nodes is the exact polynomial the constraints were posed on,
and constraints at the breakpoints and interval midpoints then hold at the 5 ms samples
up to the margins of :mod:`planner.refine.constraints`; interpolating node values, by
contrast, broke them between nodes). Breakpoints include every support switch;

- the two crossing swings are cut into intervals of about ``crossing_interval`` (40 ms),
  the step before and the step after into ``step_interval`` (80 ms: ordinary steps
  away from the obstacle), each with graded intervals of 10, 20, 30 ms at both ends —
  the ZMP crosses from one foot to the other in the 40 ms double support, which a smooth
  spline can only follow with short intervals next to it (measured: the warm start's
  ZMP error at the straddle fell from 11 cm to 1 cm with them);
- each double support is cut into ``ds_intervals`` (4) equal parts.

Quartic (C³), not cubic: the plan's ZMP is computed from second differences of the 5 ms
samples, and a jump J of the spline's third derivative at a breakpoint on a sample shows
in them as J T / 6 of acceleration; with a cubic the straddle's breakpoints put 2.5 cm of
ZMP error into the plan that the NLP never saw (measured). With a quartic the jerk is
continuous and what remains is of order T² (see ``ZMP_ACCELERATIONS`` in
:mod:`planner.refine.formulation`).

The extended knot vector repeats the first and last interval DEGREE times beyond the
window, so that position, velocity, acceleration and jerk at each end involve only the
DEGREE outermost control points: matching the analytic plan there fixes those points
(the motion is continuous with the plan up to the jerk at both ends).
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
    sample_phase: float = 0.0  # s, local time of the first sample at or after t0 (0 here)

    @property
    def duration(self) -> float:  # s
        return self.t1 - self.t0

    def structure(self) -> tuple[tuple[float, float, int | None, tuple[float, ...]], ...]:
        """What fixes the NLP's shape (durations rounded to the microsecond)."""
        return tuple(
            (round(p.start, 6), round(p.end, 6), p.swing, tuple(round(h, 6) for h in p.intervals))
            for p in self.phases
        )


def window_steps(gait: Gait) -> tuple[Step, ...]:
    """The four window steps in order; ValueError when the gait has no such sequence."""
    by_kind: dict[str, Step] = {s.kind: s for s in gait.steps}
    try:
        steps = tuple(by_kind[k] for k in WINDOW_KINDS)
    except KeyError as exc:
        raise ValueError(f"the gait has no {exc.args[0]!r} step") from None
    return steps


def window_for(gait: Gait, opts: GridOptions) -> Window:
    steps = window_steps(gait)
    t0 = steps[0].t_lift
    durations: list[tuple[float, int | None, str]] = []
    for i, s in enumerate(steps):
        if i > 0:
            durations.append((s.t_lift - steps[i - 1].t_land, None, s.kind))
        durations.append((s.t_land - s.t_lift, SWING_LEG[s.kind], s.kind))
    return Window(t0, steps[-1].t_land, phases_for(durations, opts))


def phases_for(
    durations: list[tuple[float, int | None, str]], opts: GridOptions
) -> tuple[Phase, ...]:
    """Phases with their intervals from (duration, swinging leg, step kind) in order."""
    bounds = [0.0]
    for d, _, _ in durations:
        bounds.append(bounds[-1] + d)
    out = []
    for i, (_, swing, kind) in enumerate(durations):
        a, b = bounds[i], bounds[i + 1]
        out.append(Phase(a, b, swing, intervals_for(b - a, swing, kind, opts)))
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
    eval_t: np.ndarray  # s, where constraints are posed: breakpoints, midpoints, samples
    n_ctrl: int  # control points per coordinate (n + DEGREE)
    primary: np.ndarray  # bool per eval_t: a breakpoint or a midpoint (all constraints)

    @property
    def n_intervals(self) -> int:
        return len(self.breaks) - 1

    def basis(self, t: np.ndarray, deriv: int = 0, extrapolate: bool = False) -> np.ndarray:
        """Matrix B with B @ c = the spline's ``deriv``-th derivative at times ``t``
        (outside the window: 0, or the end pieces' polynomials if ``extrapolate``)."""
        eye = np.eye(self.n_ctrl)
        spl = BSpline(self.knots, eye, DEGREE, extrapolate=extrapolate)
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


def grid_for(window: Window, sample_time: float | None = None, near: float = 0.0) -> Grid:
    """The grid of a window; with ``sample_time``, every sample within ``near`` of a
    double support is an evaluation time too (for the ZMP rows only: the ZMP moves
    fastest there and the plan is judged on its samples)."""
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
    primary_t = np.concatenate([breaks, mids])
    extra = np.zeros(0)
    if sample_time is not None and near > 0:
        t = np.arange(0.0, breaks[-1] + 1e-9, sample_time) + window.sample_phase
        ds = [p for p in window.phases if p.swing is None]
        keep = np.zeros(t.size, dtype=bool)
        for p in ds:
            keep |= (t > p.start - near) & (t < p.end + near)
        extra = t[keep]
        extra = extra[np.min(np.abs(extra[:, None] - primary_t[None, :]), axis=1) > 1e-9]
    eval_t = np.concatenate([primary_t, extra])
    order = np.argsort(eval_t)
    primary = np.concatenate([np.ones(primary_t.size, bool), np.zeros(extra.size, bool)])
    return Grid(breaks, knots, eval_t[order], len(breaks) + DEGREE - 1, primary[order])


def end_matrices(grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """DEGREE x DEGREE maps from the outermost control points to the derivatives 0 ..
    DEGREE − 1 (position, velocity, acceleration, jerk) at the window start and end."""
    t = np.array([grid.breaks[0], grid.breaks[-1]])
    rows = np.stack([grid.basis(t, d) for d in range(DEGREE)], axis=1)
    return rows[0][:, :DEGREE], rows[1][:, -DEGREE:]
