"""Properties of every plan, over a small grid of obstacles and at random (planner.plan).

Every plan returned has the properties of test_pipeline.py (CHECKS: contract fields,
uniform time, link lengths, flat non-sliding support feet, no leg outline in the safety
boundary, ZMP in the support region, knees >= q_min and consistent joints, ends standing
past the obstacle, the straddle where the feasibility put it, the first leg first); every
refusal is a Problem with status 422, slug obstacle-infeasible and a reason. The grid
(6 cases, a full plan costs seconds) spans heights and widths 0.02-0.30 m, distances 1.0
and 1.6 m, margins 0.03 and 0.02 m and both first legs.

Properties that fail today on a case are marked xfail(strict=True) with the measured
numbers (see KNOWN); they are planner bugs reported to the lead, not weakened checks.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, example, given, note, settings
from hypothesis import strategies as st
from test_pipeline import CHECKS, check_contract_fields, check_executable_3d

import planner
from planner.errors import Problem


def request(h, w, d, m, leg):
    return {
        "obstacle": {"height": h, "width": w, "distance": d},
        "limits": "report",
        "safety_margin": {"horizontal": m, "vertical": m},
        "first_leg": leg,
        "plane": "sagittal",  # the paper's chain as the paper plans it (3-D: GRID_3D below)
    }


CASES = {
    "h0.12-w0.05-d1.6-m0.03-left": request(0.12, 0.05, 1.6, 0.03, "left"),
    "h0.20-w0.02-d1.0-m0.02-right": request(0.20, 0.02, 1.0, 0.02, "right"),
    "h0.05-w0.15-d1.0-m0.02-left": request(0.05, 0.15, 1.0, 0.02, "left"),
    "h0.08-w0.20-d1.6-m0.02-right": request(0.08, 0.20, 1.6, 0.02, "right"),
    "h0.30-w0.30-d1.0-m0.03-left": request(0.30, 0.30, 1.0, 0.03, "left"),
    "h0.02-w0.30-d1.6-m0.03-right": request(0.02, 0.30, 1.6, 0.03, "right"),
    # the repeated second loops stopped at the first repetition that did not lower the
    # ZMP error: 45.9 -> 12.4 mm, 3.7x (< 5x); kept going, 2.7 mm
    "h0.05-w0.20-d1.0-m0.03-right": request(0.05, 0.20, 1.0, 0.03, "right"),
    # found by random requests: the rear ankle rests within its margin at the trailing
    # lift-off, and the foot's turn began with a 2 deg step (toe 4.7 mm under the floor)
    "h0.006-w0.143-d2.6-m0.073/0.004-right": {
        **request(0.006, 0.1432, 2.6071, 0.0725, "right"),
        "safety_margin": {"horizontal": 0.0725, "vertical": 0.0038},
    },
}

# (case, property) -> what was measured (after commit 4f9a0fe)
KNOWN = {
    ("h0.20-w0.02-d1.0-m0.02-right", "joint_limits"): "left (trailing) hip 50.4 deg at "
    "t = 10.04 s, past HRP-2's 42 deg (reported as joint_limit_excess, not enforced)",
    ("h0.05-w0.20-d1.0-m0.03-right", "joint_limits"): "left (trailing) hip 48.8 deg at "
    "t = 10.605 s, past HRP-2's 42 deg (reported as joint_limit_excess; within the range "
    "with enforce_hip_range, tests/test_checks.py)",
    ("h0.006-w0.143-d2.6-m0.073/0.004-right", "joint_limits"): "left (trailing) hip "
    "55.6 deg at t = 16.275 s, past HRP-2's 42 deg (reported as joint_limit_excess)",
}


@cache
def outcome(case: str):
    """("plan", document) or ("refused", Problem), computed once per case."""
    try:
        return "plan", planner.plan(CASES[case]).document()
    except Problem as exc:
        return "refused", exc


def check_refusal(p: Problem) -> None:
    assert p.status == 422
    assert p.slug == "obstacle-infeasible"
    assert isinstance(p.detail, str) and len(p.detail) > 20
    assert p.extra.get("reason") == p.detail
    assert p.document()["type"].endswith("/obstacle-infeasible")


@pytest.mark.parametrize("case", list(CASES))
def test_plan_has_every_property_or_is_refused(case) -> None:
    kind, value = outcome(case)
    if kind == "refused":
        check_refusal(value)
        return
    for name, check in CHECKS.items():
        if (case, name) in KNOWN:
            continue  # tested below, as a strict xfail
        check(value, CASES[case])


@pytest.mark.parametrize(
    ("case", "prop"),
    [
        pytest.param(c, p, marks=pytest.mark.xfail(strict=True, reason=f"planner bug: {why}"))
        for (c, p), why in KNOWN.items()
    ],
)
def test_known_failures(case, prop) -> None:
    kind, value = outcome(case)
    if kind == "refused":
        pytest.skip("refused now: the property does not apply")
    CHECKS[prop](value, CASES[case])


def test_min_clearance_with_a_foot_edge_level_with_the_top() -> None:
    # found by the random test below
    req = request(0.05, 0.098, 1.6, 0.03, "right")
    doc = planner.plan(req).document()
    CHECKS["min_clearance_reported"](doc, req)


def test_the_grid_has_plans_and_refusals() -> None:
    # not a property of the planner, a property of this test: both branches are exercised
    kinds = [outcome(c)[0] for c in CASES]
    assert kinds.count("plan") >= 3 and kinds.count("refused") >= 1
    # the 0.30 x 0.30 obstacle is refused by the straddle (paper §IV.A): the legs reach
    assert outcome("h0.30-w0.30-d1.0-m0.03-left")[0] == "refused"


@pytest.mark.parametrize(
    "case",
    ["h0.05-w0.15-d1.0-m0.02-left", "h0.30-w0.30-d1.0-m0.03-left", "h0.02-w0.30-d1.6-m0.03-right"],
)
def test_feasibility_answers_as_the_plan_does(case) -> None:
    """planner.check_feasibility says feasible exactly when planner.plan returns a plan
    (its docstring: the same answer POST /v1/plan gives)."""
    rep = planner.check_feasibility(CASES[case]).document()
    kind, value = outcome(case)
    assert rep["feasible"] is (kind == "plan")
    if kind == "plan":
        for k in ("step_length", "hip_height", "rear_ankle_x", "front_ankle_x"):
            assert rep[k] == pytest.approx(value["step_over"][k], abs=1e-6)
    else:
        assert rep["reason"]


def test_first_leg_left_mirrors_the_paper_case(paper_document) -> None:
    """The sagittal model is symmetric: with first_leg "left" the left foot crosses first
    and the plan is the paper plan with the legs' names swapped."""
    req = {
        "obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0},
        "first_leg": "left",
        "limits": "report",
        "plane": "sagittal",
    }
    doc = planner.plan(req).document()
    so = doc["step_over"]
    assert so["first_leg"] == "left"
    first = next(f for f in doc["footholds"] if f["kind"] == "first_over")
    assert first["foot"] == "left"
    CHECKS["first_leg_first"](doc, req)
    right = paper_document
    for k in ("step_length", "hip_height", "rear_ankle_x", "front_ankle_x"):
        assert so[k] == right["step_over"][k]
    swap = {"left": "right", "right": "left"}
    assert [(swap[f["foot"]], f["x"], f["lift_off"]) for f in doc["footholds"]] == [
        (f["foot"], f["x"], f["lift_off"]) for f in right["footholds"]
    ]
    a, b = doc["trajectory"], right["trajectory"]
    np.testing.assert_allclose(a["hip"]["x"], b["hip"]["x"], atol=2e-6)
    np.testing.assert_allclose(a["zmp"], b["zmp"], atol=2e-6)
    for side in ("left", "right"):
        for part in ("knee", "ankle"):
            for ax in ("x", "z"):
                np.testing.assert_allclose(a[side][part][ax], b[swap[side]][part][ax], atol=2e-6)
        np.testing.assert_array_equal(a[side]["support"], b[swap[side]]["support"])


# random obstacles ------------------------------------------------------------------------
FULL_PLANS = settings(
    max_examples=6,
    deadline=None,
    derandomize=True,
    phases=[Phase.explicit, Phase.generate],  # no shrinking: each example is a full plan
    suppress_health_check=[HealthCheck.too_slow],
)


@FULL_PLANS
@given(
    h=st.floats(0.02, 0.30),
    w=st.floats(0.02, 0.30),
    d=st.sampled_from([1.0, 1.6]),
    m=st.sampled_from([0.02, 0.03]),
    leg=st.sampled_from(["left", "right"]),
    enforce=st.booleans(),
)
# the trailing hip 6.8 deg past HRP-2's range unless enforced: planned within it
@example(h=0.05, w=0.20, d=1.0, m=0.03, leg="left", enforce=True)
def test_random_obstacles_are_planned_with_the_properties_or_refused(
    h, w, d, m, leg, enforce
) -> None:
    req = {**request(round(h, 3), round(w, 3), d, m, leg), "enforce_hip_range": enforce}
    note(f"request: {req}")
    try:
        doc = planner.plan(req).document()
    except Problem as exc:
        print(f"{req}: refused ({exc.detail[:60]}...)")
        check_refusal(exc)
        return
    print(f"{req}: plan")
    check_contract_fields(doc, req)
    for name, check in CHECKS.items():
        if name == "min_clearance_reported" or (name == "joint_limits" and not enforce):
            # known planner bugs, tracked by strict xfails (test_pipeline, KNOWN); the
            # joint limits hold whenever the hip range is enforced
            continue
        if name == "second_loop_5x" and enforce:
            # enforced, the re-runs' hip corrections can leave more error (a strict xfail
            # in test_checks.py): still inside the support region, which zmp_in_support checks
            continue
        check(doc, req)
    assert math.isfinite(doc["diagnostics"]["min_clearance"])


# the whole grid the issue names -------------------------------------------------------
def _grid_cases() -> dict[str, dict]:
    cases = {
        f"h{h:.2f}-w{w:.2f}": request(h, w, 1.0, 0.03, "right")
        for h in (0.02, 0.05, 0.10, 0.15, 0.20, 0.25, 0.30)
        for w in (0.02, 0.05, 0.10, 0.20, 0.30)
    }
    cases["h0.20-w0.05-left"] = request(0.20, 0.05, 1.0, 0.03, "left")
    cases["h0.10-w0.05-d1.6-m0.02"] = request(0.10, 0.05, 1.6, 0.02, "right")
    return cases


GRID = _grid_cases()
# Planned today (docs/decisions.md, "Known limits"): a regression guard, not a ceiling. The other 19
# are refused with a reason, 9 by the straddle (too wide and high) and 10 by the chain.
GRID_PLANNED = {
    *(f"h0.02-w{w:.2f}" for w in (0.02, 0.05, 0.10, 0.20)),
    *(f"h0.05-w{w:.2f}" for w in (0.02, 0.05, 0.10, 0.20)),
    *(f"h0.10-w{w:.2f}" for w in (0.02, 0.05, 0.10)),
    *(f"h0.15-w{w:.2f}" for w in (0.02, 0.05, 0.10)),
    *(f"h0.20-w{w:.2f}" for w in (0.02, 0.05)),
    "h0.20-w0.05-left",
    "h0.10-w0.05-d1.6-m0.02",
}


def check_knee_and_ankle_ranges(doc) -> None:
    """The knee and ankle ranges, always enforced; the hip's excess as reported."""
    tr, lim = doc["trajectory"], doc["robot"]["joint_limits"]
    hip_over = 0.0
    for side in ("left", "right"):
        for j in ("knee", "ankle"):
            v = np.asarray(tr["joints"][f"{side}_{j}"])
            assert lim[j][0] - 1e-6 <= v.min() and v.max() <= lim[j][1] + 1e-6, (side, j)
        h = np.asarray(tr["joints"][f"{side}_hip"])
        hip_over = max(hip_over, float(np.maximum(lim["hip"][0] - h, h - lim["hip"][1]).max()))
    excess = doc["diagnostics"]["joint_limit_excess"]["hip"]
    assert excess == pytest.approx(max(hip_over, 0.0), abs=2e-6)


@pytest.mark.parametrize("case", list(GRID))
def test_the_grid_is_planned_with_every_property_or_refused(case) -> None:
    """Heights and widths 0.02-0.30 m (3 cm margins, 1.0 m), plus the first leg left and
    another distance and margin: where a plan comes back it has every property (the hip
    range is only reported by default, see test_checks.py), elsewhere a reason."""
    req = GRID[case]
    try:
        doc = planner.plan(req).document()
    except Problem as exc:
        check_refusal(exc)
        assert case not in GRID_PLANNED, f"planned before, refused now: {exc.detail}"
        return
    for name, check in CHECKS.items():
        if name != "joint_limits":
            check(doc, req)
    check_knee_and_ankle_ranges(doc)


# the default request, in 3-D ---------------------------------------------------------------
# A spread of the 3-D grid's executable obstacles (docs/performance.md: 25 of 35, each in at
# most 3.1 s but 0.25 x 0.10 m), the default request (3-D, limits enforced): every property
# of test_pipeline.py on the 3-D document (the link lengths, knees and ZMP in 3-D, the x-z
# clearance of the published 3-D legs), every joint within its range, the yaw and roll too.
GRID_3D = ((0.02, 0.02), (0.05, 0.30), (0.10, 0.20), (0.20, 0.05), (0.30, 0.02))


@pytest.mark.parametrize(("h", "w"), GRID_3D, ids=[f"h{h:.2f}-w{w:.2f}" for h, w in GRID_3D])
def test_the_default_plan_in_3d_has_every_property(h, w) -> None:
    req = {
        "obstacle": {"height": h, "width": w, "distance": 1.0},
        "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
    }
    doc = planner.plan(req).document()
    assert doc["plane"] == "3d"
    check_executable_3d(doc, req)


# random gaits and step times, refinement on (issue 11) ----------------------------------
REFINE_OUTCOMES = {"solved", "max_time", "infeasible", "failed", "not_started"}


def _finite(node) -> bool:
    if isinstance(node, dict):
        return all(_finite(v) for v in node.values())
    if isinstance(node, list | tuple):
        return all(_finite(v) for v in node)
    if isinstance(node, np.ndarray):
        return node.dtype.kind not in "fc" or bool(np.all(np.isfinite(node)))
    if isinstance(node, float):
        return math.isfinite(node)
    return True


def check_answered(req) -> None:
    """A plan with its contract fields and a refinement record, or a 422 refusal: never any
    other exception (the HTTP layer turns those into 500s). The feasibility answer agrees."""
    try:
        doc = planner.plan(req).document()
    except Problem as exc:
        assert exc.status == 422, (exc.status, exc.detail)
        kind = "refused"
    else:
        kind = "plan"
        check_contract_fields(doc, req, refined=True)
        assert doc["refinement"]["status"] in REFINE_OUTCOMES, doc["refinement"]
        assert _finite(doc), "a non-finite number in the document"
    rep = planner.check_feasibility(req).document()
    assert rep["feasible"] is (kind == "plan"), rep
    print(f"{req}: {kind}" + (f" ({doc['refinement']['status']})" if kind == "plan" else ""))


def test_issue_11_shorter_single_supports_with_refinement_are_answered() -> None:
    # was HTTP 500 at 1.5 s: IndexError in the first refinement's grid (an empty clearance
    # span). 1.2 s: the faster crossing's solvers, which other tests build too (random
    # timings with refinement: test_random_gaits_with_refinement_are_answered).
    req = {
        **request(0.20, 0.02, 1.0, 0.02, "right"),
        "refine": {"enabled": True},
        "gait": {"step_times": {"over_single": 1.2}},
    }
    check_answered(req)


_st = st.floats  # the request's bounds (planner.answer.schemas)


@FULL_PLANS
@given(
    h=_st(0.02, 0.25),
    w=_st(0.02, 0.2),
    leg=st.sampled_from(["left", "right"]),
    sample_time=st.sampled_from([0.002, 0.005, 0.01, 0.02]) | _st(0.002, 0.02),
    gait=st.fixed_dictionaries(
        {},
        optional={
            "nominal_step": _st(0.05, 0.4),
            "swing_height": _st(0.01, 0.2),
            "apex_clearance": _st(0.0, 0.2),
            "hip_tolerance": _st(0.0, 0.1),
        },
    ),
    times=st.fixed_dictionaries(
        {"over_single": _st(0.5, 5.0)},
        optional={
            "normal_single": _st(0.3, 5.0),
            "normal_double": _st(0.005, 2.0),
            "over_double": _st(0.005, 2.0),
            "start": _st(0.2, 10.0),
            "end": _st(0.5, 10.0),
        },
    ),
    wall=_st(0.2, 2.0),
)
def test_random_gaits_with_refinement_are_answered(
    h, w, leg, sample_time, gait, times, wall
) -> None:
    req = {
        **request(round(h, 3), round(w, 3), 1.0, 0.02, leg),
        "sample_time": sample_time,
        "gait": {**gait, "step_times": times},
        "refine": {"enabled": True, "max_wall_time": wall},
    }
    note(f"request: {req}")
    check_answered(req)
