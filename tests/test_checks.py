"""The hip range on request (``enforce_hip_range``): planned for, checked, refused with why.

Knee and ankle ranges are always enforced (tests/test_pipeline.py, test_properties.py);
the hip range only when the request asks, because the trailing leg of the paper's case
needs more extension than HRP-2's 42 deg. Enforced, the P1/P2 searches (planner.points)
keep the hip within the range and the adapter corrects samples that leave it
(planner.adapter); the checks (planner.checks) refuse what is still out, with numbers
that are checked against the excess they measured. The plans made within the range are
checked with every property of tests/test_pipeline.py, the joint limits included.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from test_pipeline import CHECKS

import planner
from planner.checks import _range_reason
from planner.errors import Problem
from planner.pipeline import HIP_NOTE

PAPER_REQUEST = {
    "obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0},
    "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
}
HIP_RANGE = (math.radians(-125.0), math.radians(42.0))  # HRP-2 (robot.joint_limits.hip)


def request(h: float, w: float, margin: float, enforce: bool) -> dict:
    return {
        "obstacle": {"height": h, "width": w, "distance": 1.0},
        "safety_margin": {"horizontal": margin, "vertical": margin},
        "enforce_hip_range": enforce,
    }


def test_hip_range_is_reported_by_default(paper_document) -> None:
    assert paper_document["request"]["enforce_hip_range"] is False
    hip = np.asarray(paper_document["trajectory"]["joints"]["left_hip"])
    excess = paper_document["diagnostics"]["joint_limit_excess"]["hip"]
    assert excess == pytest.approx(hip.max() - HIP_RANGE[1], abs=2e-6)
    assert math.degrees(excess) > 10.0  # the trailing leg's extension (docs/method.md)


def test_enforced_hip_range_refuses_the_paper_case() -> None:
    # Within HRP-2's hip range the trailing leg has no P1/P2 late enough for its foot to
    # reach the landing (docs/decisions.md): refused, with the reason, as any other refusal.
    with pytest.raises(Problem) as exc:
        planner.plan({**PAPER_REQUEST, "enforce_hip_range": True})
    p = exc.value
    assert (p.status, p.slug) == (422, "obstacle-infeasible")
    assert p.extra["reason"] == p.detail and len(p.detail) > 20
    # the chain's own reason, and that it was held to the hip's range
    assert p.detail.startswith("a leg cannot follow the planned motion")
    assert p.detail.endswith(HIP_NOTE)


def test_a_straddle_refusal_is_not_blamed_on_the_hip_range() -> None:
    # too large for the legs whatever the hip range (the straddle, §IV.A, keeps it anyway)
    with pytest.raises(Problem) as exc:
        planner.plan(request(0.60, 0.05, 0.03, True))
    assert exc.value.extra["stage"] == "straddle"
    assert HIP_NOTE not in exc.value.detail


def test_a_hip_range_refusal_gives_the_side_the_direction_and_the_numbers() -> None:
    # 0.05 x 0.30 m: the trailing (left) hip extends past 42 deg even with the range
    # planned for; the reason's peak is the excess the checks measured.
    with pytest.raises(Problem) as exc:
        planner.plan(request(0.05, 0.30, 0.03, True))
    p = exc.value
    assert (p.status, p.slug) == (422, "obstacle-infeasible")
    assert "left hip" in p.detail and "more hip extension" in p.detail
    assert "enforce_hip_range" in p.detail  # says how a plan may be had anyway
    m = re.search(r"from t = ([\d.]+) s, reaching ([\d.-]+) deg at t = ([\d.]+) s", p.detail)
    assert m, p.detail
    first, peak, t_peak = (float(g) for g in m.groups())
    assert first < t_peak
    excess = p.extra["joint_limit_excess"]["hip"]
    assert math.radians(peak) == pytest.approx(HIP_RANGE[1] + excess, abs=math.radians(0.05))


@pytest.mark.xfail(
    strict=True,
    reason="planner limit, measured after commit bc59d83 with 5 repeated loops: planned "
    "within the hip range (the leading hip's flexion corrected) but the final ZMP error is "
    "22.1 mm, only 2.1x below the first loop's 47.2 mm (the hip corrections of the re-runs "
    "are not compensated as well as the collision ones); inside the support region",
)
def test_enforced_lower_obstacle_keeps_the_second_loop_ratio() -> None:
    req = request(0.15, 0.05, 0.03, True)
    doc = planner.plan(req).document()
    CHECKS["second_loop_5x"](doc, req)


def test_enforced_hip_range_changes_nothing_where_the_hip_stays_within_it() -> None:
    req = {**PAPER_REQUEST, "obstacle": {"height": 0.10, "width": 0.05, "distance": 1.0}}
    reported = planner.plan(req).document()
    enforced = planner.plan({**req, "enforce_hip_range": True}).document()
    assert enforced["request"]["enforce_hip_range"] is True
    assert enforced["diagnostics"]["joint_limit_excess"]["hip"] == 0.0
    for side in ("left", "right"):
        a = np.asarray(enforced["trajectory"]["joints"][f"{side}_hip"])
        assert a.min() >= HIP_RANGE[0] and a.max() <= HIP_RANGE[1]
        np.testing.assert_array_equal(a, reported["trajectory"]["joints"][f"{side}_hip"])
    np.testing.assert_array_equal(enforced["trajectory"]["zmp"], reported["trajectory"]["zmp"])


@pytest.mark.parametrize(
    ("h", "w", "margin"),
    # the trailing hip 12.1 / 6.3 / 6.8 deg out of range when only reported
    [(0.20, 0.02, 0.02), (0.02, 0.20, 0.03), (0.05, 0.20, 0.03)],
)
def test_enforced_hip_range_is_planned_for(h, w, margin) -> None:
    reported = planner.plan(request(h, w, margin, False)).document()
    assert reported["diagnostics"]["joint_limit_excess"]["hip"] > math.radians(5.0)
    req = request(h, w, margin, True)
    doc = planner.plan(req).document()
    assert doc["diagnostics"]["joint_limit_excess"] == {"hip": 0.0, "knee": 0.0, "ankle": 0.0}
    for check in CHECKS.values():  # every property, joint_limits included
        check(doc, req)


@pytest.mark.parametrize("bad", ["yes", 1, 0, None, [True]])
def test_enforce_hip_range_must_be_a_boolean(bad) -> None:
    with pytest.raises(Problem) as exc:
        planner.plan({**PAPER_REQUEST, "enforce_hip_range": bad})
    p = exc.value
    assert (p.status, p.slug) == (422, "validation-error")
    assert "enforce_hip_range" in json.dumps(p.document())


def test_range_reason_names_the_side_the_direction_and_the_peak() -> None:
    t = np.arange(6) * 0.005
    lim = (-1.0, 0.5)
    ext = np.array([0.0, 0.4, 0.6, 0.8, 0.55, 0.2])  # out from t = 0.010, peak 0.8 at 0.015
    r = _range_reason("left", "hip", ext, lim, (ext < lim[0]) | (ext > lim[1]), t)
    assert r.startswith("the left hip would leave its range [-57, 29] deg from t = 0.010 s")
    assert f"reaching {math.degrees(0.8):.1f} deg at t = 0.015 s" in r
    assert "more hip extension" in r
    flex = np.array([0.0, -1.2, -1.5, -1.1, -0.5, 0.0])  # flexion past the low limit
    r = _range_reason("right", "hip", flex, lim, (flex < lim[0]) | (flex > lim[1]), t)
    assert "right hip" in r and "more hip flexion" in r
    assert f"reaching {math.degrees(-1.5):.1f} deg at t = 0.010 s" in r
    knee = np.array([0.3, 2.7, 0.3, 0.3, 0.3, 0.3])
    r = _range_reason("left", "knee", knee, (0.0, 2.6), knee > 2.6, t)
    assert "left knee" in r and "enforce_hip_range" not in r
