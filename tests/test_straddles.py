"""planner.pipeline.attempts: which straddles a plan may use, in which order (the second stages'
shares of the budget are tested with them, in tests/test_executable.py)."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

import planner.api as api
from planner.optimisation.grid import ExecOptions
from planner.pipeline.attempts import FIRST_ITERATIONS, SHORT_TOLERANCE, attempts
from planner.problem import CROSSING_TIMES


def _request(height: float, width: float, **extra) -> dict:
    return {
        "obstacle": {"height": height, "width": width, "distance": 1.0},
        "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
        **extra,
    }


FIXED = {"step_times": {"over_single": 2.0}}


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        (
            {},
            [(45, 0.02, None), (45, 0.0, None), (45, 0.02, 1.2), (25, 0.02, None), (25, 0.0, None)],
        ),
        ({"gait": {"hip_tolerance": 0.0}}, [(45, 0.0, None), (45, 0.0, 1.2), (25, 0.0, None)]),
        ({"limits": "report"}, [(45, 0.02, None), (25, 0.02, None)]),
        # the request sets the crossing timing (to its default): the planner keeps it
        ({"gait": FIXED}, [(45, 0.02, None), (45, 0.0, None), (25, 0.02, None), (25, 0.0, None)]),
        # other step times set, the crossing's left free
        (
            {"gait": {"step_times": {"normal_single": 0.8}}},
            [(45, 0.02, None), (45, 0.0, None), (45, 0.02, 1.2), (25, 0.02, None), (25, 0.0, None)],
        ),
        # the request's own crossing is the faster one: nothing else to try
        (
            {"gait": {"step_times": {"over_single": 1.2}}},
            [(45, 0.02, None), (45, 0.0, None), (25, 0.02, None), (25, 0.0, None)],
        ),
    ],
)
def test_short_and_retimed_straddles_only_where_they_can_help(extra: dict, expected: list) -> None:
    problem = api._problem(api.parse_request(_request(0.05, 0.20, **extra)))
    got = [(round(math.degrees(a.knee)), a.tolerance, a.over_single) for a in attempts(problem)]
    assert got == expected
    assert problem.timing_free is ("over_single" not in str(extra))


def test_a_retimed_attempt_changes_only_the_crossing_single_supports() -> None:
    problem = api._problem(api.parse_request(_request(0.05, 0.20)))
    att = next(a for a in attempts(problem) if a.retimed)
    gait = att.gait(problem.gait)
    assert gait.times == replace(problem.gait.times, over_single=CROSSING_TIMES[0])
    assert (gait.straddle_knee_min, gait.hip_tolerance) == (att.knee, att.tolerance)
    assert att.label() == {"knee_min_deg": 45.0, "hip_tolerance": 0.02, "over_single": 1.2}
    # the crossing steps of its gait take 1.2 s, the normal steps keep theirs
    from planner.chain.delta import check_feasibility
    from planner.chain.footholds import gait_for

    p = replace(problem, gait=gait)
    steps = gait_for(p, check_feasibility(p)).steps
    durations = sorted({round(s.t_land - s.t_lift, 6) for s in steps})
    assert durations == [problem.gait.times.normal_single, 1.2]


def test_short_straddles_are_shorter() -> None:
    # The short straddle is sized for the exact hip: never longer than the request's.
    from planner.chain.delta import check_feasibility

    problem = api._problem(api.parse_request(_request(0.15, 0.05)))
    own = check_feasibility(problem)
    short = check_feasibility(
        replace(problem, gait=replace(problem.gait, hip_tolerance=SHORT_TOLERANCE))
    )
    assert own.feasible and short.feasible
    assert short.step_length < own.step_length - 1e-3


def test_the_first_straddles_iterations_fit_the_named_cases() -> None:
    # the named cases' first straddles need 147 and 141 iterations, 0.02 x 0.30 m 163
    # (tests/test_executable.py)
    assert 163 < FIRST_ITERATIONS <= ExecOptions().max_iterations
