"""planner.straddles: which straddles a plan may use, in which order (the second stages'
shares of the budget are tested with them, in tests/test_executable.py)."""

from __future__ import annotations

import math

import pytest

import planner.api as api
from planner.executable.grid import ExecOptions
from planner.straddles import FIRST_ITERATIONS, SHORT_TOLERANCE, attempts


def _request(height: float, width: float, **extra) -> dict:
    return {
        "obstacle": {"height": height, "width": width, "distance": 1.0},
        "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
        **extra,
    }


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        ({}, [(45, 0.02), (45, 0.0), (25, 0.02), (25, 0.0)]),
        ({"gait": {"hip_tolerance": 0.0}}, [(45, 0.0), (25, 0.0)]),
        ({"limits": "report"}, [(45, 0.02), (25, 0.02)]),
    ],
)
def test_short_straddles_only_where_they_can_help(extra: dict, expected: list) -> None:
    import planner.api as api

    problem = api._problem(api.parse_request(_request(0.05, 0.20, **extra)))
    got = [(round(math.degrees(a.knee)), a.tolerance) for a in attempts(problem)]
    assert got == expected


def test_short_straddles_are_shorter() -> None:
    # The short straddle is sized for the exact hip: never longer than the request's.
    from dataclasses import replace

    from planner.pipeline import check_feasibility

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
