"""The refinement window, the correction spline's knots and the nodes where rows are posed.

Window: from the lift-off of the step before the obstacle (kind ``before``) to the
touch-down of the step after it (``after``): four slow single supports (the second leg
to the rear foothold, the first leg over, the second leg over, the first leg beyond)
and the three short double supports between them. Outside it the analytic plan is kept.

Motion: the analytic plan *plus a correction* δ(t), a quartic B-spline on a coarse knot
vector (:class:`GridOptions`). The plan already carries everything fast — the 40 ms ZMP
transfers of the double supports, the swings — at its own 5 ms samples; the correction
only has to be smooth, so it needs few intervals: each 2 s single support is cut into
graded intervals (short next to the support switches, where the ZMP error and margin
are tightest, long in the middle), each double support is one interval. The refined
motion at a 5 ms sample is the plan's sample plus δ there, exactly, so nothing is
interpolated (the engineering notes record how interpolating coarse node values broke
the constraints between nodes). Quartic: δ is C³, so at a breakpoint on a sample its
jerk does not jump into the plan's second-difference ZMP.

The extended knot vector repeats the first and last interval DEGREE times beyond the
window; the DEGREE outermost control points are fixed to 0, so δ and its first three
derivatives vanish at both ends (the motion joins the analytic plan up to the jerk).

Nodes: 5 ms samples of the window (integer indices from its start) where rows are
posed — so that at a node the NLP's multibody ZMP, computed from the samples before,
at and after it by the plan's own second differences, *is* the plan's ZMP there:

- ZMP rows: every ``near_spacing`` within ``zmp_near`` of a double support (where the
  ZMP crosses from one foot to the other and the margins are tightest), every
  ``zmp_spacing`` in the single supports;
- clearance rows: every ``clear_spacing`` in the spans of :data:`CLEARANCE_SPANS`, where
  a leg piece comes within a few centimetres of the safety boundary.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline

from planner.footholds import Gait, Step

DEGREE = 4  # quartic: C³, see the module docstring
WINDOW_KINDS = ("before", "first_over", "second_over", "after")
# Which leg swings in each window step: the step before and the second crossing move the
# second (trailing) leg, the first crossing and the step after move the first leg.
SWING_LEG = {"before": 1, "first_over": 0, "second_over": 1, "after": 0}

# Where a leg piece comes near the safety boundary, as (leg, piece, phase index, start,
# end): seconds from the start of that phase of the window (negative: from its end).
# Measured on the analytic plans of 0.10 to 0.20 m obstacles at 1.0 m (0.05 and 0.02 m
# wide): every sample where a piece is within 4.5 cm of the boundary lies in these spans
# (widened by 0.1 s); elsewhere every piece is farther, and thighs always are (12 cm or
# more). A stance foot cannot move (its correction is 0), so it has no rows. Phases:
# 0 before, 1 ds, 2 first_over, 3 ds, 4 second_over, 5 ds, 6 after.
# The single-support spans were measured on SPAN_SINGLE-long single supports; the swing
# polynomials are timed in fractions of the swing (planner.swing.TIMINGS), so on another
# duration they are scaled with it. Double-support spans are clipped to the phase.
CLEARANCE_SPANS: tuple[tuple[int, int, int, float, float], ...] = (
    (0, 1, 0, 1.3, 2.0),  # first leg's shank, standing in front of the obstacle
    (0, 1, 1, 0.0, 0.04),
    (0, 1, 2, 0.0, 0.3),  # ... lifting off
    (0, 1, 2, 1.3, 2.0),  # ... landing beyond it
    (0, 1, 3, 0.0, 0.04),
    (0, 1, 4, 0.0, 0.25),
    (0, 2, 2, 0.0, 2.0),  # first leg's foot over the obstacle
    (0, 2, 6, 0.0, 0.8),  # ... lifting off beside the boundary
    (1, 1, 0, 1.6, 2.0),  # second leg's shank landing behind the obstacle
    (1, 1, 1, 0.0, 0.04),
    (1, 1, 2, 1.2, 2.0),  # ... standing there while the hip moves over
    (1, 1, 3, 0.0, 0.04),
    (1, 1, 4, 0.0, 0.45),  # ... lifting off
    (1, 1, 4, 0.85, 1.3),  # ... over the top
    (1, 2, 0, 1.6, 2.0),  # second leg's foot landing behind the obstacle
    (1, 2, 4, 0.0, 2.0),  # ... over the obstacle
)
SPAN_SINGLE = 2.0  # s, the single-support duration CLEARANCE_SPANS were measured on


@dataclass(frozen=True)
class Phase:
    """One support phase of the window (local time, from the window start)."""

    start: float  # s
    end: float  # s
    swing: int | None  # 0 first leg, 1 second leg, None: double support
    intervals: tuple[float, ...]  # s, lengths of the spline intervals in the phase


@dataclass(frozen=True)
class GridOptions:
    # Fractions of a single support cut into spline intervals (graded: short at the
    # support switches, long in the middle).
    single: tuple[float, ...] = (0.05, 0.1, 0.15, 0.2, 0.2, 0.15, 0.1, 0.05)
    ds_intervals: int = 1  # spline intervals per double support
    zmp_near: float = 0.02  # s, ZMP rows this close to a double support every near_spacing
    zmp_spacing: float = 0.16  # s, ZMP rows elsewhere
    near_spacing: float = 0.02  # s, between the ZMP rows near a double support
    clear_spacing: float = 0.08  # s, clearance rows in CLEARANCE_SPANS


@dataclass(frozen=True)
class Window:
    """Where the window lies in a plan (absolute times) and its phases."""

    t0: float  # s, window start (lift-off of the step before)
    t1: float  # s, window end (touch-down of the step after)
    phases: tuple[Phase, ...]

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
    for i, (_, swing, _kind) in enumerate(durations):
        a, b = bounds[i], bounds[i + 1]
        if swing is None:
            iv = tuple([(b - a) / opts.ds_intervals] * opts.ds_intervals)
        else:
            iv = tuple((b - a) * f / sum(opts.single) for f in opts.single)
        out.append(Phase(a, b, swing, iv))
    return tuple(out)


@dataclass(frozen=True)
class Grid:
    """Breakpoints, the extended knot vector and the nodes (local time)."""

    breaks: np.ndarray  # s, n + 1 breakpoints from 0 to the window length
    knots: np.ndarray  # s, extended knot vector (n + 1 + 2 DEGREE knots)
    n_ctrl: int  # control points per coordinate (n + DEGREE)
    sample_time: float  # s
    n_samples: int  # samples in the window, both ends included
    nodes: np.ndarray  # int, sample indices (from the window start) with rows
    zmp: np.ndarray  # bool per node: ZMP rows there
    weight: np.ndarray  # s per node: the span of time its ZMP cost term stands for
    clear_spacing: float  # s, between clearance nodes

    @property
    def n_intervals(self) -> int:
        return len(self.breaks) - 1

    @property
    def node_t(self) -> np.ndarray:  # s
        return self.nodes * self.sample_time

    def basis(self, t: np.ndarray, deriv: int = 0) -> np.ndarray:
        """Matrix B with B @ c = the spline's ``deriv``-th derivative at times ``t``
        (0 outside the window: the correction vanishes there)."""
        t = np.asarray(t, dtype=float)
        spl = BSpline(self.knots, np.eye(self.n_ctrl), DEGREE, extrapolate=False)
        inside = (t >= self.breaks[0] - 1e-12) & (t <= self.breaks[-1] + 1e-12)
        tt = np.clip(t, self.breaks[0], self.breaks[-1] - 1e-12)
        out = np.nan_to_num(spl(tt, nu=deriv))
        out[~inside] = 0.0
        return out


def grid_for(window: Window, sample_time: float, opts: GridOptions) -> Grid:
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
    T = sample_time
    n_samples = round(window.duration / T) + 1
    t = np.arange(n_samples) * T
    near = np.zeros(n_samples, dtype=bool)
    for p in window.phases:
        if p.swing is None:
            near |= (t > p.start - opts.zmp_near - 1e-9) & (t < p.end + opts.zmp_near + 1e-9)
    step = max(1, round(opts.zmp_spacing / T))
    near &= np.arange(n_samples) % max(1, round(opts.near_spacing / T)) == 0
    zmp = near | (np.arange(n_samples) % step == 0)
    zmp[[0, -1]] = False  # pinned by the end conditions: the plan's own values
    clear = np.zeros(n_samples, dtype=bool)
    cstep = max(1, round(opts.clear_spacing / T))
    for span in clearance_spans(window):
        _, _, a, b = span
        k = np.arange(int(np.ceil(a / T - 1e-9)), int(np.floor(b / T + 1e-9)) + 1)
        if k.size == 0:  # a span shorter than a sample, between two samples: no row
            continue
        clear[k[(k % cstep == 0) | (k == k[0]) | (k == k[-1])]] = True
    nodes = np.flatnonzero(zmp | clear)
    zk = np.flatnonzero(zmp)
    # Each ZMP node stands for the time half-way to its neighbours (a quadrature weight).
    mid = 0.5 * (zk[1:] + zk[:-1]) * T
    edges = np.concatenate([[0.0], mid, [t[-1]]])
    w = np.zeros(nodes.size)
    w[np.isin(nodes, zk)] = np.diff(edges)
    return Grid(
        breaks,
        knots,
        breaks.size + DEGREE - 1,
        T,
        n_samples,
        nodes,
        zmp[nodes],
        w,
        opts.clear_spacing,
    )


def clearance_spans(window: Window) -> list[tuple[int, int, float, float]]:
    """(leg, piece, start, end) in local time: CLEARANCE_SPANS on this window's phases
    (single-support spans scaled to the phase's duration; start <= end always)."""
    out = []
    for leg, piece, ph, a, b in CLEARANCE_SPANS:
        p = window.phases[ph]
        d = p.end - p.start
        if p.swing is not None:
            a, b = a * d / SPAN_SINGLE, b * d / SPAN_SINGLE
        start = p.start + (a if a >= 0 else d + a)
        end = p.start + (b if b >= 0 else d + b)
        start, end = max(start, p.start), min(end, p.end)
        out.append((leg, piece, start, max(start, end)))
    return out
