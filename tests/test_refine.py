"""planner.optimisation.refine: the refinement a caller asks for is the second stage's
problem run on the returned plan (its cost, its limits, its checks).

Wherever the second stage gives an executable plan, the refinement solves too (issue 25: the
old refinement, an OCP of its own, ended ``failed`` on a 0.25 m tall, 3 cm wide obstacle
whose plan the second stage makes executable). A refined plan passes every check of every
plan (the same ``verify``) and keeps every joint limit; a refinement that cannot finish
returns the plan as it was, with the reason; the refinement never changes the plan of a
request that does not ask for it (tests/test_golden.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from plans import plan_of
from test_executable import _request as request
from test_executable import assert_executable

import planner
from planner.errors import Problem

# A sample of the grid's executable obstacles (docs/performance.md): analytic plans
# (0.10 x 0.05, 0.05 x 0.20 m) and optimised ones from the low swings (0.20 x 0.05 m, the
# paper's case; 0.25 x 0.03 m, the obstacle the old refinement failed on).
SAMPLE = [(0.10, 0.05), (0.05, 0.20), (0.20, 0.05), (0.25, 0.03)]


def refined_request(height: float, width: float) -> dict:
    return request(height, width, refine={"enabled": True, "max_wall_time": 20.0})


@pytest.fixture(scope="module")
def sample():
    """(height, width) -> (the default plan's document, the refined one's)."""
    out = {}
    for h, w in SAMPLE:
        plain = plan_of(request(h, w)).document()  # shared with tests/test_golden.py
        refined = planner.plan(refined_request(h, w))
        out[(h, w)] = (plain, refined.document())
    return out


@pytest.mark.parametrize(("height", "width"), SAMPLE)
def test_refinement_solves_wherever_the_second_stage_does(sample, height, width) -> None:
    plain, refined = sample[(height, width)]
    assert plain["refinement"] == {"status": "not_requested"}
    r = refined["refinement"]
    assert r["status"] == "solved", r
    assert r["returned"] == "refined plan"
    assert r["iterations"] > 0 and r["rounds"] >= 1
    assert_executable(refined, refined_request(height, width))
    # The refinement reshapes the motion (the second stage's cost), inside its window.
    hip, hip0 = (np.asarray(d["trajectory"]["hip"]["x"]) for d in (refined, plain))
    assert hip.shape == hip0.shape and np.abs(hip - hip0).max() > 1e-6
    assert refined["footholds"] == plain["footholds"]
    assert refined["diagnostics"]["min_clearance"] > 0.0
    assert refined["diagnostics"]["min_zmp_margin"] > 0.0
    t = refined["diagnostics"]["timings_ms"]
    assert "refine" in t and t["refine_solve"] == pytest.approx(1000 * r["solve_time"], abs=1e-3)
    assert t["refine_build"] == pytest.approx(1000 * r["build_time"], abs=1e-3)


def test_refined_support_feet_stay_still(sample) -> None:
    """A foot that bears weight stays where the plan put it, flat (the second stage's
    correction is zero there)."""
    for plain, refined in sample.values():
        for side in ("left", "right"):
            new, old = refined["trajectory"][side], plain["trajectory"][side]
            sup = np.asarray(new["support"], dtype=bool)
            assert np.array_equal(sup, np.asarray(old["support"], dtype=bool))
            for key in ("x", "z"):
                a, b = np.asarray(new["ankle"][key])[sup], np.asarray(old["ankle"][key])[sup]
                assert np.abs(a - b).max() <= 1e-9
            assert np.abs(np.asarray(new["foot_pitch"])[sup]).max() <= 1e-9


def test_a_refinement_out_of_time_returns_the_plan_as_it_was() -> None:
    req = request(0.10, 0.05)
    plain = planner.plan(req)
    out = planner.plan({**req, "refine": {"enabled": True, "max_wall_time": 1e-3}})
    r = out.refinement
    assert r["status"] == "max_time", r
    assert r["returned"] == "the plan as it was" and r["reason"]
    assert np.array_equal(out.final.hip_x, plain.final.hip_x)
    assert np.array_equal(out.mb_final.zmp, plain.mb_final.zmp)


@pytest.mark.parametrize(
    ("refine", "loc"),
    [
        ({"enabled": True, "max_wall_time": 0.0}, "max_wall_time"),
        ({"enabled": True, "max_wall_time": -1.0}, "max_wall_time"),
        ({"enabled": True, "max_wall_time": 61.0}, "max_wall_time"),
        ({"enabled": True, "max_wall_time": float("nan")}, "max_wall_time"),
        ({"enabled": True, "max_wall_time": True}, "max_wall_time"),
        ({"enabled": True, "max_wall_time": "5"}, "max_wall_time"),
        ({"enabled": "yes"}, "enabled"),
        ({"enabled": True, "budget": 5.0}, "budget"),
    ],
)
def test_bad_refine_options_are_refused(refine, loc) -> None:
    with pytest.raises(Problem) as exc:
        planner.plan({**request(0.2, 0.05), "refine": refine})
    p = exc.value
    assert p.status == 422 and p.slug == "validation-error"
    assert [e["loc"] for e in p.document()["errors"]] == [["refine", loc]]


def test_a_request_needing_a_new_phase_structure_answers_within_its_budget() -> None:
    # Issue 26, item 8 (schemathesis): 0.10 x 0.05 m with over_double 1.0 and start 2.0
    # and the refinement on needs a phase structure no warm-up prepares; building its
    # solvers ate the whole 30 s budget (a 504 after 30 s). Its NLP is now assembled from
    # the compiled node functions shared by every structure (0.2-1 s): the plan, solved.
    import time

    import orjson

    from app import worker
    from planner.answer.schemas import PlanRequest

    body = {
        "obstacle": {"height": 0.10, "width": 0.05, "distance": 1.0},
        "gait": {"step_times": {"over_double": 1.0, "start": 2.0}},
        "refine": {"enabled": True},
    }
    opts = worker.Options(deadline=time.monotonic() + 30.0, budget_s=30.0)
    out = worker.compute("plan", PlanRequest.model_validate(body), opts)
    assert out.status == 200, out.body[:300]
    doc = orjson.loads(out.body)
    assert doc["second_stage"]["status"] == "solved"
    assert doc["refinement"]["status"] == "solved"
    assert "second_stage_build" in out.timings_ms
