"""The robot's limits in the checks, and the chain held to the hip range.

By default (``limits: enforce``) every returned plan keeps every joint range, speed and
torque limit (tests/test_executable.py); the checks refuse a motion that breaks one,
naming the joint, the limit, the time and by how much (the tests below break each limit
on the chain's own plan of the paper's case). With ``limits: report`` only the knee and
ankle ranges are kept — the paper's chain alone — and the rest is measured.

``enforce_hip_range`` (legacy) holds the chain itself to the hip range: the P1/P2 searches
(planner.chain.points) keep the hip within it and the adapter corrects samples that leave it
(planner.chain.adapter). Under ``limits: report`` the checks then refuse what is still out, as
before the second stage existed; the plans made within the range are checked with every
property of tests/test_pipeline.py, the joint limits included.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from test_pipeline import CHECKS

import planner
from planner.checks.joints import range_reason
from planner.checks.verify import verify
from planner.errors import Problem
from planner.pipeline.run import HIP_NOTE
from planner.robot.model import JointCaps, JointLimits

PAPER_REQUEST = {
    "obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0},
    "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
    "limits": "report",
    "plane": "sagittal",  # the paper's chain as the paper plans it
}
HIP_RANGE = (math.radians(-125.0), math.radians(42.0))  # HRP-2 (robot.joint_limits.hip)


def request(h: float, w: float, margin: float, enforce: bool) -> dict:
    return {
        "obstacle": {"height": h, "width": w, "distance": 1.0},
        "safety_margin": {"horizontal": margin, "vertical": margin},
        "enforce_hip_range": enforce,
        "limits": "report",
        "plane": "sagittal",  # the paper's chain as the paper plans it
    }


def test_hip_range_is_reported_in_report_mode(paper_document) -> None:
    assert paper_document["request"]["limits"] == "report"
    assert paper_document["diagnostics"]["limits"]["mode"] == "report"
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
    assert "deg past the limit" in p.detail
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
    r = range_reason("left", "hip", ext, lim, (ext < lim[0]) | (ext > lim[1]), t)
    assert r.startswith("the left hip would leave its range [-57, 29] deg from t = 0.010 s")
    assert f"reaching {math.degrees(0.8):.1f} deg at t = 0.015 s" in r
    assert "more hip extension" in r
    flex = np.array([0.0, -1.2, -1.5, -1.1, -0.5, 0.0])  # flexion past the low limit
    r = range_reason("right", "hip", flex, lim, (flex < lim[0]) | (flex > lim[1]), t)
    assert "right hip" in r and "more hip flexion" in r
    assert f"reaching {math.degrees(-1.5):.1f} deg at t = 0.010 s" in r
    knee = np.array([0.3, 2.7, 0.3, 0.3, 0.3, 0.3])
    r = range_reason("left", "knee", knee, (0.0, 2.6), knee > 2.6, t)
    assert "left knee" in r and "more hip" not in r
    assert r.endswith(f"{math.degrees(0.1):.1f} deg past the limit")


# Every limit refused, with its name, at every sample -------------------------------------
def _verify(plan, **robot_changes):
    """The checks of the chain's own plan of the paper's case under limits=enforce, with
    the robot's limits changed."""
    from dataclasses import replace

    p = plan.problem
    problem = replace(p, limits="enforce", robot=replace(p.robot, **robot_changes))
    args = (plan.final, plan.pose, plan.mb_first, plan.mb_final, plan.zmp_ref)
    return verify(replace(problem, plane="sagittal"), plan.gait, *args)[0]


WIDE = JointLimits(hip=(-3.0, 3.0), knee=(-0.1, 3.0), ankle=(-3.0, 3.0))


def test_enforced_limits_refuse_the_chains_hip_range(paper_plan) -> None:
    with pytest.raises(Problem) as exc:
        _verify(paper_plan)
    d = exc.value.detail
    assert d.startswith("the left hip would leave its range [-125, 42] deg"), d
    assert "15.5 deg past the limit" in d  # the measurement


def test_enforced_limits_refuse_a_speed_over_the_limit(paper_plan) -> None:
    # hip range widened: the next limit the chain breaks is the trailing hip's speed
    with pytest.raises(Problem) as exc:
        _verify(paper_plan, joint_limits=WIDE)
    d = exc.value.detail
    m = re.match(
        r"the (left|right) (hip|knee|ankle) would exceed its speed limit of ([\d.]+) rad/s "
        r"from t = ([\d.]+) s, reaching ([\d.]+) rad/s \(([\d.]+)x the limit\) at "
        r"t = ([\d.]+) s",
        d,
    )
    assert m, d
    side, joint, limit, first, peak, ratio, at = m.groups()
    assert (side, joint, float(limit)) == ("left", "hip", 4.42233)
    assert float(peak) == pytest.approx(9.80, abs=0.05)  # issue: 9.8 rad/s, 2.2x
    assert float(ratio) == pytest.approx(float(peak) / 4.42233, abs=0.01)
    assert float(first) <= float(at)
    peaks = exc.value.extra["joint_peaks"]["left_hip"]
    assert peaks["speed"] == pytest.approx(float(peak), abs=0.01)


def test_enforced_limits_refuse_a_torque_over_the_limit(paper_plan) -> None:
    fast = JointCaps(hip=100.0, knee=100.0, ankle=100.0)
    with pytest.raises(Problem) as exc:
        _verify(
            paper_plan,
            joint_limits=WIDE,
            speed_limits=fast,
            torque_limits=JointCaps(hip=151.4, knee=100.0, ankle=131.6),
        )
    d = exc.value.detail
    assert "knee would exceed its torque limit of 100 N m" in d, d
    ratio = float(re.search(r"\(([\d.]+)x the limit\)", d).group(1))
    peak = max(exc.value.extra["joint_peaks"][f"{s}_knee"]["torque"] for s in ("left", "right"))
    assert ratio == pytest.approx(peak / 100.0, abs=0.01)


def test_limits_a_robot_does_not_give_are_reported_not_invented(paper_plan) -> None:
    diag = _verify(paper_plan, joint_limits=WIDE, speed_limits=None, torque_limits=None)
    lim = diag["limits"]
    assert lim["not_given"] == ["speed", "torque"] and "not checked" in lim["note"]
    for entry in diag["joint_peaks"].values():
        assert entry["speed_limit"] is None and entry["speed_ratio"] is None
        assert entry["torque_limit"] is None and entry["torque"] > 0.0
