"""The second stage's window and its phases (the span of the plan it may change).

Window: from the lift-off of the step before the obstacle (kind ``before``) to the
touch-down of the step after it (``after``): four slow single supports (the second leg
to the rear foothold, the first leg over, the second leg over, the first leg beyond)
and the three short double supports between them. Outside it the chain's plan is kept.

Each phase is cut into the correction spline's intervals (:class:`WindowOptions`):
each single support into graded intervals (short next to the support switches, where
the ZMP error and margin are tightest, long in the middle), each double support into
one. The spline itself and the nodes where rows are posed are
:mod:`planner.optimisation.grid`'s; the window's phase structure (:meth:`Window.structure`)
is what fixes the shape of the built NLP.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.chain.footholds import Gait, Step

WINDOW_KINDS = ("before", "first_over", "second_over", "after")
# Which leg swings in each window step: the step before and the second crossing move the
# second (trailing) leg, the first crossing and the step after move the first leg.
SWING_LEG = {"before": 1, "first_over": 0, "second_over": 1, "after": 0}
TOL = 1e-9  # s, time comparisons on the window


@dataclass(frozen=True)
class Phase:
    """One support phase of the window (local time, from the window start)."""

    start: float  # s
    end: float  # s
    swing: int | None  # 0 first leg, 1 second leg, None: double support
    intervals: tuple[float, ...]  # s, lengths of the spline intervals in the phase


@dataclass(frozen=True)
class WindowOptions:
    # Fractions of a single support cut into spline intervals (graded: short at the
    # support switches, long in the middle).
    single: tuple[float, ...] = (0.05, 0.1, 0.15, 0.2, 0.2, 0.15, 0.1, 0.05)
    ds_intervals: int = 1  # spline intervals per double support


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


def window_for(gait: Gait, opts: WindowOptions) -> Window:
    steps = window_steps(gait)
    t0 = steps[0].t_lift
    durations: list[tuple[float, int | None, str]] = []
    for i, s in enumerate(steps):
        if i > 0:
            durations.append((s.t_lift - steps[i - 1].t_land, None, s.kind))
        durations.append((s.t_land - s.t_lift, SWING_LEG[s.kind], s.kind))
    return Window(t0, steps[-1].t_land, phases_for(durations, opts))


def phases_for(
    durations: list[tuple[float, int | None, str]], opts: WindowOptions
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


def canonical(window: Window, opts: WindowOptions) -> Window:
    """The window its structure alone fixes: from t = 0, each phase's duration rounded to
    the microsecond (the structure's rounding), its intervals cut from that. A request's
    own window differs from another's of the same structure by about 1e-15 s (its phases
    are differences of absolute times); an NLP built on this one is the same whichever
    request builds it, so that a plan depends on its request only."""
    durations = [(round(p.end - p.start, 6), p.swing, "") for p in window.phases]
    phases = phases_for(durations, opts)
    return Window(0.0, phases[-1].end, phases)


def swinging(window: Window, leg: int, t: np.ndarray) -> np.ndarray:
    """True where ``leg`` (0 first, 1 second) swings at local times t (open intervals)."""
    out = np.zeros(np.shape(t), dtype=bool)
    for p in window.phases:
        if p.swing == leg:
            out |= (t > p.start + TOL) & (t < p.end - TOL)
    return out
