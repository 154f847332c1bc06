"""planner.refine on real plans: the client always gets a valid plan — a refined one that
keeps every plan property at every 5 ms sample and is no worse than the analytic plan in
ZMP error and margin, or the analytic plan itself with the reason — and the time budget
is honoured.

Cases: the paper's (0.20 m high, 0.05 m wide, 3 cm margins, 1.0 m ahead) and a small grid
of other feasible obstacles. One solver is built per test process (the first refinement)
and reused, as in a service worker.

Every case asserts status "solved" (not only a valid fallback): the refinement must
actually deliver on the paper's case and on the grid of other feasible obstacles.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

import planner
from planner.errors import Problem
from planner.kinematics import frame_point, joints_from_angles
from planner.multibody import second_derivative
from planner.pipeline import support_interval, verify
from planner.refine import refine_plan, warmup
from planner.refine.driver import FLOOR_TOLERANCE, GRID, SLIP_LIMIT
from planner.refine.grid import window_for

GRID_CASES = [(0.10, 0.05), (0.12, 0.05), (0.15, 0.05), (0.18, 0.02)]


def analytic(height: float, width: float):
    try:
        return planner.plan(
            {"obstacle": {"height": height, "width": width, "distance": 1.0}, "limits": "report"}
        )
    except Problem as exc:  # the analytic chain's own coverage is tested elsewhere
        pytest.skip(f"analytic planner refuses {height} x {width}: {exc.detail}")


@pytest.fixture(scope="module")
def refined_paper(paper_plan):
    return refine_plan(paper_plan, 60.0)


def window_slice(plan) -> slice:
    w = window_for(plan.gait, GRID)
    T = plan.problem.sample_time
    return slice(round(w.t0 / T), round(w.t1 / T) + 1)


def check_outcome(plan, refined) -> None:
    """A complete refinement record, and either a refined plan with every property or the
    analytic plan unchanged."""
    r = refined.refinement
    for key in ("status", "iterations", "solve_time", "build_time", "objective", "before"):
        assert key in r
    assert r["status"] in ("solved", "max_time", "infeasible", "failed")
    assert r["before"]["max_zmp_error"] == plan.diagnostics["max_zmp_error"]
    if r["status"] == "solved":
        check_properties(plan, refined)
    else:
        assert r["returned"] == "analytic plan"
        assert refined.final is plan.final and refined.diagnostics == plan.diagnostics
        assert r["after"] == r["before"]
        if r["status"] == "failed":
            assert r.get("reason") or r["ipopt_status"] != "Solve_Succeeded"
    assert refined.document()["refinement"]["status"] == r["status"]


def check_properties(plan, refined) -> None:
    """Every property of the plan, recomputed at every sample of the refined motion."""
    r = refined.refinement
    assert r["status"] == "solved", r
    assert r["constraint_violation"] <= 1e-6
    robot, m, pose = refined.problem.robot, refined.final, refined.pose
    # The analytic plan's own checks (clearance at every sample, knees, ZMP in support).
    diag = verify(refined.problem, m, pose, refined.mb_first, refined.mb_final, refined.zmp_ref)
    for k in ("min_clearance", "min_zmp_margin", "max_zmp_error", "min_knee_angle"):
        assert refined.diagnostics[k] == diag[k]
    # No worse than the analytic plan.
    assert diag["max_zmp_error"] <= plan.diagnostics["max_zmp_error"]
    assert diag["min_zmp_margin"] >= plan.diagnostics["min_zmp_margin"]
    lo, hi = support_interval(robot, m)
    assert np.all(m.left.support | m.right.support)
    assert np.all((refined.mb_final.zmp >= lo) & (refined.mb_final.zmp <= hi))
    jl = robot.joint_limits
    for side in ("left", "right"):
        leg, f, f0 = getattr(pose, side), getattr(m, side), getattr(plan.final, side)
        knee = leg.thigh - leg.shank
        assert knee.min() >= robot.knee_min - 1e-9
        j = joints_from_angles(pose.trunk, leg)
        j0 = joints_from_angles(plan.pose.trunk, getattr(plan.pose, side))
        for name in ("hip", "knee", "ankle"):
            # Within the robot's range, or no farther out than the analytic plan goes (its
            # hip exceeds HRP-2's extension: reported, not enforced, see docs/method.md).
            v, v0 = np.asarray(getattr(j, name)), np.asarray(getattr(j0, name))
            lo, hi = min(getattr(jl, name)[0], v0.min()), max(getattr(jl, name)[1], v0.max())
            assert v.min() >= lo - 1e-6 and v.max() <= hi + 1e-6, (side, name)
        for px in (-robot.foot.heel, robot.foot.toe):  # sole corners above the floor
            _, z = frame_point(f.x, f.z, f.pitch, px, -robot.ankle_height)
            assert z.min() >= -FLOOR_TOLERANCE
        # Support phases unchanged, stance feet flat and on their footholds.
        np.testing.assert_array_equal(f.support, f0.support)
        sup = f.support
        assert np.abs(f.pitch[sup]).max() <= 1e-6
        slip = np.hypot(f.x[sup] - f0.x[sup], f.z[sup] - f0.z[sup])
        assert slip.max() <= SLIP_LIMIT  # they do not move at all
    # Outside the window the analytic motion is kept; at its ends the motion is smooth.
    sl = window_slice(plan)
    T = plan.problem.sample_time
    for name in ("hip_x", "hip_z"):
        a, b = getattr(plan.final, name), getattr(m, name)
        np.testing.assert_array_equal(a[: sl.start], b[: sl.start])
        np.testing.assert_array_equal(a[sl.stop :], b[sl.stop :])
        acc_a, acc_b = second_derivative(a, T), second_derivative(b, T)
        for i in (sl.start, sl.stop - 1):
            assert abs(acc_b[i] - acc_a[i]) < 0.05  # m/s², position to jerk matched
    # The document carries the refined motion and the refinement record.
    doc = refined.document()
    assert doc["refinement"]["status"] == "solved"
    assert len(doc["trajectory"]["zmp"]) == len(doc["trajectory"]["t"])
    for key in ("iterations", "solve_time", "build_time", "objective", "before", "after"):
        assert key in doc["refinement"]


def test_paper_case_refined(paper_plan, refined_paper):
    assert refined_paper.refinement["status"] == "solved", refined_paper.refinement
    check_outcome(paper_plan, refined_paper)
    # The input plan is not changed (refine_plan is pure).
    assert paper_plan.refinement == {"status": "not_requested"}


@pytest.mark.parametrize(("height", "width"), GRID_CASES)
def test_grid_case_refined(height, width, refined_paper):
    plan = analytic(height, width)
    refined = refine_plan(plan, 20.0)
    assert refined.refinement["status"] == "solved", refined.refinement
    check_outcome(plan, refined)


def test_solver_is_built_once(paper_plan, refined_paper):
    assert warmup(paper_plan.problem.robot) == 0.0  # already built by the first refinement
    again = refine_plan(paper_plan, 60.0)
    assert again.refinement["build_time"] == 0.0
    assert again.refinement["status"] == refined_paper.refinement["status"]


def test_tiny_budget_returns_the_analytic_plan(paper_plan, refined_paper):
    t0 = time.perf_counter()
    out = refine_plan(paper_plan, 0.05)
    elapsed = time.perf_counter() - t0
    assert out.refinement["status"] == "max_time"
    assert out.refinement["returned"] == "analytic plan"
    assert out.final is paper_plan.final and out.diagnostics == paper_plan.diagnostics
    assert elapsed <= 0.05 * 1.1


def test_budget_honoured_while_solving(paper_plan, refined_paper):
    """A budget well below a full solve stops Ipopt (iteration callback) in time."""
    budget = 0.5 * refined_paper.refinement["total_time"]
    t0 = time.perf_counter()
    out = refine_plan(paper_plan, budget)
    elapsed = time.perf_counter() - t0
    assert out.refinement["status"] == "max_time"
    assert out.final is paper_plan.final
    assert elapsed <= budget * 1.1


def test_other_step_times_get_their_own_solver():
    """A plan with non-default step-over times has another window structure: a solver of
    its own is built (a second one in the process) and the outcome is complete and valid."""
    req = {
        "obstacle": {"height": 0.15, "width": 0.05, "distance": 1.0},
        "limits": "report",
        "gait": {"step_times": {"over_single": 2.2}},
    }
    plan = planner.plan(req)
    refined = refine_plan(plan, 20.0)
    assert refined.refinement["build_time"] > 0.0  # not the default structure's solver
    assert refined.refinement["grid"]["window"][1] - refined.refinement["grid"]["window"][0] == (
        pytest.approx(4 * 2.2 + 3 * 0.04)
    )
    check_outcome(plan, refined)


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
def test_bad_refine_options_are_refused(refine, loc):
    req = {
        "obstacle": {"height": 0.2, "width": 0.05, "distance": 1.0},
        "refine": refine,
        "limits": "report",
    }
    with pytest.raises(Problem) as exc:
        planner.plan(req)
    p = exc.value
    assert p.status == 422 and p.slug == "validation-error"
    assert [e["loc"] for e in p.document()["errors"]] == [["refine", loc]]
