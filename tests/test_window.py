"""planner.optimisation.window: the second stage's window, its phases and its canonical form."""

from __future__ import annotations

import pytest

import planner.api as api
from planner.chain.delta import check_feasibility
from planner.chain.footholds import gait_for
from planner.optimisation.window import SWING_LEG, WindowOptions, canonical, window_for


def window(height: float, width: float, **extra):
    req = {"obstacle": {"height": height, "width": width, "distance": 1.0}, **extra}
    p = api._problem(api.parse_request(req))
    return window_for(gait_for(p, check_feasibility(p)), WindowOptions())


def test_the_window_spans_the_four_steps_and_three_double_supports() -> None:
    w = window(0.20, 0.05)
    assert [p.swing for p in w.phases] == [
        SWING_LEG["before"], None, SWING_LEG["first_over"], None, SWING_LEG["second_over"],
        None, SWING_LEG["after"],
    ]  # fmt: skip
    assert w.duration == pytest.approx(4 * 2.0 + 3 * 0.04, abs=1e-12)
    for p in w.phases:
        assert sum(p.intervals) == pytest.approx(p.end - p.start, abs=1e-12)


def test_the_canonical_window_is_the_same_whichever_request_builds_it() -> None:
    # The paper's case and 0.02 x 0.20 m share a phase structure, but their phases are
    # differences of absolute times: 0.040000000000000036 s against 0.03999999999999915 s.
    # An NLP built on the request's own window made a plan's last published digit depend
    # on which request built the cached solver (issue 26); built on the canonical window,
    # it is the same for both, bit for bit.
    paper, other = window(0.20, 0.05), window(0.02, 0.20)
    assert paper.structure() == other.structure() and paper.phases != other.phases
    a, b = canonical(paper, WindowOptions()), canonical(other, WindowOptions())
    assert a == b and a.t0 == 0.0 and a.structure() == paper.structure()
    for p, q in zip(a.phases, paper.phases, strict=True):
        assert p.end - p.start == pytest.approx(q.end - q.start, abs=1e-9)
    # another timing is another structure, with its own canonical window
    fast = canonical(window(0.20, 0.05, gait={"step_times": {"over_single": 1.2}}), WindowOptions())
    assert fast != a and fast.duration == pytest.approx(4 * 1.2 + 3 * 0.04, abs=1e-12)
