"""planner.pipeline.warm: the second stage warm-started from the robot's atlas (issue 28)."""

from __future__ import annotations

import functools
import importlib
import statistics
from dataclasses import replace

import pytest
from test_pipeline import check_executable_3d

import planner
from planner.memory.atlas import Hint
from planner.optimisation.solve import Solution
from planner.pipeline.warm import WARM_ITERATIONS

run_module = importlib.import_module("planner.pipeline.run")  # (the package exports run())
MARGINS = {"horizontal": 0.03, "vertical": 0.03}
# obstacles between the atlas's nodes (none on one), at distances it was not built at
BETWEEN = [(0.20, 0.05, 1.0), (0.187, 0.071, 1.23), (0.163, 0.13, 0.9), (0.241, 0.038, 1.1)]


def _req(h: float, w: float, d: float, **extra) -> dict:
    return {"obstacle": {"height": h, "width": w, "distance": d}, "safety_margin": MARGINS, **extra}


@functools.cache
def _warm(h: float, w: float, d: float):
    return planner.plan(_req(h, w, d))


@pytest.mark.parametrize(("h", "w", "d"), BETWEEN)
def test_a_warm_start_gives_a_plan_that_passescheck_executable_3d(h, w, d) -> None:
    req = _req(h, w, d)
    plan = _warm(h, w, d)
    s = plan.second
    assert s["warm_start"] == "atlas", s
    assert s["iterations"] <= WARM_ITERATIONS
    assert len(s["atlas_corners"]) >= 1
    assert abs(sum(c[2] for c in s["atlas_corners"]) - 1.0) < 1e-5
    doc = plan.document()
    assert doc["plane"] == "3d" and doc["second_stage"]["warm_start"] == "atlas"
    check_executable_3d(doc, req)


def test_warm_starts_take_at_most_three_ipopt_iterations_at_the_median() -> None:
    its = [_warm(*case).second["iterations"] for case in BETWEEN]
    assert statistics.median(its) <= 3, its


def test_the_chain_alone_answers_first_where_every_corner_is_the_chains() -> None:
    plan = planner.plan(_req(0.06, 0.05, 1.0))
    assert plan.second["status"] == "not_needed"


def test_atlas_false_plans_as_without_one() -> None:
    plan = planner.plan(_req(0.20, 0.05, 1.0, atlas=False))
    assert plan.second["warm_start"] == "low"


def test_a_warm_start_that_fails_falls_back_to_the_chains_starts(monkeypatch) -> None:
    real = run_module.atlas_hints

    def broken(problem):
        hints = real(problem)
        assert hints
        bad = [
            replace(h, solution=Solution(h.solution.x + 5.0, h.solution.lam_g, h.solution.lam_x))
            for h in hints
        ]
        return bad

    monkeypatch.setattr(run_module, "atlas_hints", broken)
    req = _req(0.20, 0.05, 1.0)
    plan = planner.plan(req)
    assert plan.second["warm_start"] in ("low", "chain")
    check_executable_3d(plan.document(), req)


def test_a_hint_whose_straddle_is_refused_gives_way_to_the_next(monkeypatch) -> None:
    real = run_module.atlas_hints

    def refused_first(problem):
        hints = real(problem)
        # a straddle that no obstacle has: the knee bent at least 80 deg
        bent = replace(hints[0], attempt=replace(hints[0].attempt, knee=1.4))
        return [bent, *hints]

    monkeypatch.setattr(run_module, "atlas_hints", refused_first)
    plan = planner.plan(_req(0.20, 0.05, 1.0))
    assert plan.second["warm_start"] == "atlas"
    assert plan.diagnostics["straddle_knee_min_deg"] == 45.0


def test_no_atlas_serves_another_robot_model_or_timing() -> None:
    from planner.answer.schemas import PlanRequest, to_problem
    from planner.robot.model import robot_to_dict

    robot = robot_to_dict(planner.robot.builtin.builtin_robots()["hrp2"])
    robot["links"]["trunk"]["mass"] += 1.0
    req = PlanRequest.model_validate(_req(0.2, 0.05, 1.0, robot=robot))
    assert run_module.atlas_hints(to_problem(req)) == []
    timed = _req(0.2, 0.05, 1.0, gait={"step_times": {"over_single": 1.5}})
    assert run_module.atlas_hints(to_problem(PlanRequest.model_validate(timed))) == []
    others = ({"swings": "low"}, {"limits": "report"}, {"atlas": False}, {"plane": "sagittal"})
    for extra in others:
        p = to_problem(PlanRequest.model_validate(_req(0.2, 0.05, 1.0, **extra)))
        assert run_module.atlas_hints(p) == [], extra
    hints = run_module.atlas_hints(to_problem(PlanRequest.model_validate(_req(0.2, 0.05, 1.0))))
    assert hints and all(isinstance(h, Hint) for h in hints)
