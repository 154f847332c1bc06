"""planner.checks: the hip range on request (``enforce_hip_range``) and its refusal reason.

Knee and ankle ranges are always enforced (tests/test_pipeline.py, test_properties.py);
the hip range only when the request asks, because the trailing leg of the paper's case
needs more extension than HRP-2's 42 deg. The numbers a refusal gives are checked against
the joint angles of the plan the same chain returns when the range is only reported.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

import planner
from planner.checks import _range_reason
from planner.errors import Problem

PAPER_REQUEST = {
    "obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0},
    "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
}
HIP_RANGE = (math.radians(-125.0), math.radians(42.0))  # HRP-2 (robot.joint_limits.hip)


def test_hip_range_is_reported_by_default(paper_document) -> None:
    assert paper_document["request"]["enforce_hip_range"] is False
    hip = np.asarray(paper_document["trajectory"]["joints"]["left_hip"])
    excess = paper_document["diagnostics"]["joint_limit_excess"]["hip"]
    assert excess == pytest.approx(hip.max() - HIP_RANGE[1], abs=2e-6)
    assert math.degrees(excess) > 10.0  # the trailing leg's extension (README)


def test_enforced_hip_range_refuses_the_paper_case_with_the_numbers(paper_document) -> None:
    with pytest.raises(Problem) as exc:
        planner.plan({**PAPER_REQUEST, "enforce_hip_range": True})
    p = exc.value
    assert (p.status, p.slug) == (422, "obstacle-infeasible")
    assert p.extra["reason"] == p.detail
    assert "left hip" in p.detail and "extension" in p.detail
    assert "enforce_hip_range" in p.detail  # says how to get the plan anyway
    # The reported peak and the first sample out of range are the report-mode plan's (the
    # same chain, refused at its checks instead of returned).
    t = np.asarray(paper_document["trajectory"]["t"])
    hip = np.asarray(paper_document["trajectory"]["joints"]["left_hip"])
    m = re.search(r"from t = ([\d.]+) s, reaching ([\d.-]+) deg at t = ([\d.]+) s", p.detail)
    assert m, p.detail
    first, peak, t_peak = (float(g) for g in m.groups())
    out = np.flatnonzero(hip > HIP_RANGE[1] + 1e-6)
    assert first == pytest.approx(t[out[0]], abs=1e-9)
    assert peak == pytest.approx(math.degrees(hip.max()), abs=0.05)
    assert t_peak == pytest.approx(t[np.argmax(hip)], abs=1e-9)
    excess = p.extra["joint_limit_excess"]["hip"]
    assert excess == paper_document["diagnostics"]["joint_limit_excess"]["hip"]


def test_enforced_hip_range_leaves_a_plan_within_it_unchanged() -> None:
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
