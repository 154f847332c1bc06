"""The second stage (planner.executable): the paper's case made executable by HRP-2.

The paper's chain alone plans the paper's case with the trailing hip 15.5 deg past HRP-2's
range and 2.2x its speed limit (tests/test_checks.py); by default the plan that comes back
keeps every joint range, speed and torque limit at every 5 ms sample, plus every property
of tests/test_pipeline.py (clearance, knees, floor, ZMP in the support region, flat and
still stance feet), checked here on the document itself, independently of the planner's
own checks.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PAPER_REQUEST
from test_pipeline import CHECKS

import planner
from planner.dynamics import joint_torques
from planner.executable import ExecOptions
from planner.executable.grid import nodes_for, spline_for
from planner.refine.grid import GridOptions, window_for

SIDES = ("left", "right")
JOINTS = ("hip", "knee", "ankle")


def test_the_paper_case_is_executable(executable_document) -> None:
    doc = executable_document
    assert doc["diagnostics"]["stage"] == "optimised"
    s = doc["second_stage"]
    assert s["status"] == "solved" and 5 <= s["iterations"] <= 150
    assert "left hip would leave its range" in s["chain_refusal"]
    robot, tr = doc["robot"], doc["trajectory"]
    T = doc["request"]["sample_time"]
    for side in SIDES:
        for j in JOINTS:
            q = np.asarray(tr["joints"][f"{side}_{j}"])
            lo, hi = robot["joint_limits"][j]
            assert lo - 1e-6 <= q.min() and q.max() <= hi + 1e-6, (side, j)
            # speeds from the published angles, independently of the planner's own
            speed = np.abs(np.gradient(q, T)).max()
            assert speed <= robot["speed_limits"][j] * (1 + 1e-6), (side, j, speed)
            tau = np.abs(np.asarray(tr["joint_torques"][f"{side}_{j}"])).max()
            assert tau <= robot["torque_limits"][j] * (1 + 1e-6), (side, j, tau)
    peaks = doc["diagnostics"]["joint_peaks"]
    assert max(p["speed_ratio"] for p in peaks.values()) <= 1.0
    assert max(p["torque_ratio"] for p in peaks.values()) <= 1.0
    assert doc["diagnostics"]["joint_limit_excess"] == {"hip": 0.0, "knee": 0.0, "ankle": 0.0}
    # Every property of a plan but two of the chain's own: the optimiser keeps the ZMP in
    # the support region without tracking the reference (second_loop_5x), and it may move
    # the straddle's hip beyond δ_DS's tolerance (the footholds it keeps: below).
    for name, check in CHECKS.items():
        if name not in ("second_loop_5x", "straddle"):
            check(doc, PAPER_REQUEST)
    so, kinds = doc["step_over"], {f.get("kind"): f for f in doc["footholds"]}
    t = np.asarray(tr["t"])
    m = (t >= kinds["first_over"]["touch_down"]) & (t <= kinds["second_over"]["lift_off"])
    for kind, x in (("first_over", so["front_ankle_x"]), ("second_over", so["rear_ankle_x"])):
        ax = np.asarray(tr[kinds[kind]["foot"]]["ankle"]["x"])[m]
        assert np.abs(ax - x).max() < 1e-6


def test_the_published_torques_are_the_inverse_dynamics_of_the_published_motion(
    executable_plan, executable_document
) -> None:
    p, tr = executable_plan, executable_document["trajectory"]
    m = p.final
    T = p.problem.sample_time
    tau = joint_torques(
        p.problem.robot, p.pose, m.left.x, m.right.x, m.left.support, m.right.support, T
    )
    for key, v in tau.items():
        np.testing.assert_allclose(tr["joint_torques"][key], v, atol=1e-6)


def test_the_swing_soles_apex_is_reported(executable_document) -> None:
    doc = executable_document
    apex = doc["diagnostics"]["swing_sole_apex"]
    top = 0.20 + 0.03
    for side in SIDES:
        f = doc["trajectory"][side]
        ax, az, pitch = (
            np.asarray(f["ankle"]["x"]),
            np.asarray(f["ankle"]["z"]),
            np.asarray(f["foot_pitch"]),
        )
        sw = ~np.asarray(f["support"])
        over = sw & (ax + 0.1356 > 1.0 - 0.03) & (ax - 0.105 < 1.05 + 0.03)
        # the outline's lowest point (a foot can turn past vertical over the obstacle)
        low = np.min(
            [
                az[over] + np.sin(pitch[over]) * px + np.cos(pitch[over]) * pz
                for px, pz in doc["robot"]["outlines"]["foot"]
            ],
            axis=0,
        )
        assert apex[side] == pytest.approx(low.max() - top, abs=1e-6)
        assert 0.0 < apex[side] < 0.6


def test_limits_report_keeps_the_chains_plan(paper_document) -> None:
    assert paper_document["diagnostics"]["stage"] == "analytic"
    assert paper_document["second_stage"] == {"status": "not_needed"}


def test_legacy_enforce_hip_range_is_accepted() -> None:
    # the hip range is always kept now; the field still parses (and holds the chain to it)
    req = planner.api.parse_request({**PAPER_REQUEST, "enforce_hip_range": True})
    assert req.enforce_hip_range is True and req.limits == "enforce"


def test_nodes_cover_the_window_and_the_double_supports_densely() -> None:
    import planner.api as api
    from planner.pipeline import check_feasibility, gait_for

    problem = api._problem(api.parse_request(PAPER_REQUEST))
    gait = gait_for(problem, check_feasibility(problem))
    window = window_for(gait, GridOptions())
    opts = ExecOptions()
    nodes = nodes_for(window, 0.005, opts)
    t = nodes.limit * 0.005
    for p in window.phases:
        if p.swing is None:  # every sample of a double support is a node
            k = np.arange(round(p.start / 0.005), round(p.end / 0.005) + 1)
            assert np.isin(k, nodes.limit).all()
    assert np.diff(t).max() <= opts.zmp_spacing + 1e-9
    assert np.diff(nodes.clear).max() * 0.005 <= opts.clear_spacing + 1e-9
    spl = spline_for(window, opts)
    # the correction vanishes with three derivatives at both ends of the window
    B = spl.basis(np.array([0.0, window.duration]))
    assert np.abs(B[:, 4:-4]).max() < 1e-12
