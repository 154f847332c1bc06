"""planner.refine.grid: the window's knots and nodes for every valid set of step times.

Regression (issue 11): with ``over_single = 1.5`` s the clearance spans measured on 2 s
single supports started after their phase ended, ``grid_for`` indexed an empty span and a
valid request got HTTP 500. The spans now scale with the single support's duration.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.footholds import StepTimes
from planner.refine.driver import GRID, window_from_times
from planner.refine.grid import CLEARANCE_SPANS, SPAN_SINGLE, clearance_spans, grid_for


def check_grid(times: StepTimes, sample_time: float) -> None:
    window = window_from_times(times)
    grid = grid_for(window, sample_time, GRID)
    assert grid.nodes.size > 0 and np.all(np.diff(grid.nodes) > 0)
    assert grid.nodes[0] >= 0 and grid.nodes[-1] < grid.n_samples
    assert np.all(np.diff(grid.breaks) > 0)
    assert grid.weight.sum() == pytest.approx((grid.n_samples - 1) * sample_time, rel=1e-9)
    spans = clearance_spans(window)
    assert len(spans) == len(CLEARANCE_SPANS)
    for (_, _, ph, _, _), (_, _, a, b) in zip(CLEARANCE_SPANS, spans, strict=True):
        p = window.phases[ph]
        assert p.start - 1e-12 <= a <= b <= p.end + 1e-12


def test_the_issue_11_step_times_have_a_grid() -> None:
    check_grid(StepTimes(over_single=1.5), 0.005)


def test_spans_scale_with_the_single_support() -> None:
    base = clearance_spans(window_from_times(StepTimes()))
    half = clearance_spans(window_from_times(StepTimes(over_single=SPAN_SINGLE / 2)))
    w0, w1 = window_from_times(StepTimes()), window_from_times(StepTimes(over_single=1.0))
    for (_, _, ph, *_), (_, _, a0, b0), (_, _, a1, b1) in zip(
        CLEARANCE_SPANS, base, half, strict=True
    ):
        if w0.phases[ph].swing is None:
            continue
        # at the same fraction of the phase
        assert (a1 - w1.phases[ph].start) == pytest.approx((a0 - w0.phases[ph].start) / 2)
        assert (b1 - w1.phases[ph].start) == pytest.approx((b0 - w0.phases[ph].start) / 2)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    over_single=st.floats(0.5, 5.0),
    over_double=st.floats(0.005, 2.0),
    sample_time=st.floats(0.002, 0.02),
)
def test_every_valid_step_time_has_a_grid(over_single, over_double, sample_time) -> None:
    # the request's bounds (planner.schemas.StepTimesIn, PlanRequest.sample_time)
    check_grid(StepTimes(over_single=over_single, over_double=over_double), sample_time)


def test_the_formulation_cache_is_bounded(monkeypatch) -> None:
    # each formulation costs 50-500 MB and the step times are the client's: a bounded cache
    from planner.refine import formulation

    built = []
    monkeypatch.setattr(formulation, "_CACHE", type(formulation._CACHE)())
    monkeypatch.setattr(formulation, "build", lambda *a: built.append(a) or object())
    robot = object()
    windows = [window_from_times(StepTimes(over_single=s)) for s in (1.0, 1.5, 2.0)]
    for w in [*windows, windows[2], windows[0]]:
        formulation.formulation_for(robot, w, GRID, 0.005)  # type: ignore[arg-type]
    assert len(formulation._CACHE) == formulation._CACHE_SIZE == 2
    # 1.0, 1.5, 2.0 built; 2.0 cached; 1.0 evicted (least recently used) and built again
    assert len(built) == 4
