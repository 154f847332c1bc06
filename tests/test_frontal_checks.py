"""planner.checks.frontal: the plan in 3-D, its support polygon, its yaw and roll joints."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from planner.checks.frontal import lateral_plan, support_margin, verify_frontal
from planner.errors import Problem
from planner.robot.frontal import RollJoint
from planner.robot.legs3d import LegJoints3D, leg_fk


def _enforced(plan):
    return replace(plan.problem, limits="enforce")


def test_the_support_polygon_of_one_sole_is_its_rectangle(plan_3d) -> None:
    p = plan_3d
    robot, m = p.problem.robot, p.final
    single = np.flatnonzero(m.left.support & ~m.right.support)
    k = int(single[len(single) // 2])
    x = float(m.left.x[k])
    # the left sole: x from x - heel to x + toe, y from 0.026 to 0.164 m (HRP-2)
    zx = np.full(m.t.size, x + 0.02)
    zy = np.full(m.t.size, 0.15)
    d = support_margin(robot, m, zx, zy)
    assert d[k] == pytest.approx(0.164 - 0.15, abs=1e-9)  # nearest edge: the outer one
    zy[:] = 0.20  # 3.6 cm outside the outer edge
    assert support_margin(robot, m, zx, zy)[k] == pytest.approx(-0.036, abs=1e-9)
    zx[:], zy[:] = x - robot.foot.heel + 0.01, 0.1
    assert support_margin(robot, m, zx, zy)[k] == pytest.approx(0.01, abs=1e-9)


def test_the_support_polygon_in_double_support_is_both_soles_hull(plan_3d) -> None:
    p = plan_3d
    robot, m = p.problem.robot, p.final
    k = 0  # standing: both soles side by side, ankles at x = 0, y = ±0.095 m
    assert m.left.support[k] and m.right.support[k]
    zero = np.zeros(m.t.size)
    d = support_margin(robot, m, zero, zero)
    # midway between the soles: the hull's nearest edges are the heel and toe lines
    assert d[k] == pytest.approx(min(robot.foot.heel, robot.foot.toe), abs=1e-9)
    d = support_margin(robot, m, zero, zero + 0.16)
    assert d[k] == pytest.approx(0.164 - 0.16, abs=1e-9)


def test_the_paper_case_is_executable_in_3d(document_3d) -> None:
    doc = document_3d
    assert doc["plane"] == "3d"
    diag = doc["diagnostics"]
    assert diag["min_zmp_margin"] > 0.0 and diag["plane"] == "3d"
    assert diag["max_zmp_error_y"] < 0.004  # Kajita 2003: 0.4 cm after the second loop
    assert diag["lateral"]["max_overreach"] == 0.0
    robot, traj = doc["robot"], doc["trajectory"]
    for side in ("left", "right"):
        for name in ("hip_yaw", "hip_roll", "ankle_roll"):
            lo, hi = robot["joint_limits"][name]
            if side == "right":
                lo, hi = -hi, -lo
            q = np.asarray(traj["joints"][f"{side}_{name}"])
            assert lo <= q.min() and q.max() <= hi, (side, name)
            v = np.abs(np.asarray(traj["joint_velocities"][f"{side}_{name}"]))
            assert v.max() <= robot["speed_limits"][name]
        assert all(
            f["y"] == pytest.approx(0.095 if f["foot"] == "left" else -0.095)
            for f in doc["footholds"]
        )
    # the ZMP leaves the walking line: under the stance sole in single support
    zy = np.asarray(traj["zmp_y"])
    assert zy.max() > 0.06 and zy.min() < -0.06
    assert np.abs(np.asarray(traj["cog"]["y"])).max() > 0.05  # the body sways


def test_forward_kinematics_of_the_published_angles_gives_the_published_legs(
    plan_3d, document_3d
) -> None:
    robot, traj = plan_3d.problem.robot, document_3d["trajectory"]
    hip = np.stack([np.asarray(traj["hip"][k]) for k in ("x", "y", "z")], axis=1)
    for side, sign in (("left", 0.5), ("right", -0.5)):
        j = traj["joints"]
        q = LegJoints3D(
            *(
                np.asarray(j[f"{side}_{n}"])
                for n in ("hip_yaw", "hip_roll", "hip", "knee", "ankle", "ankle_roll")
            )
        )
        hip_joint = hip + np.array([0.0, sign * robot.frontal.hip_width, 0.0])
        knee, ankle, R = leg_fk(robot, np.asarray(traj["trunk_pitch"]), hip_joint, q)
        leg = traj[side]
        for got, name in ((knee, "knee"), (ankle, "ankle")):
            want = np.stack([np.asarray(leg[name][k]) for k in ("x", "y", "z")], axis=1)
            assert np.abs(got - want).max() < 1e-6
        assert np.abs(R[:, 2, 1]).max() < 1e-6  # the soles flat sideways


def test_a_plan_pushed_outside_the_support_polygon_is_refused(plan_3d) -> None:
    p = plan_3d
    lat = lateral_plan(p.problem, p.gait, p.final)
    m = p.final
    single = m.right.support & ~m.left.support
    pushed = replace(lat, zmp=np.where(single, lat.zmp - 0.1, lat.zmp))  # past the outer edge
    with pytest.raises(Problem) as exc:
        verify_frontal(_enforced(p), m, pushed, p.mb_final.zmp, p.pose)
    assert "leave the support polygon" in exc.value.detail
    assert exc.value.extra["min_zmp_margin"] < -0.02


@pytest.mark.parametrize(
    ("joint", "limit", "text"),
    [
        ("hip_roll", RollJoint(math.radians(-2.0), math.radians(2.0), 3.8, 175.4), "range"),
        ("ankle_roll", RollJoint(math.radians(-35.0), math.radians(20.0), 0.05, 73.1), "speed"),
        ("hip_yaw", RollJoint(math.radians(-30.0), math.radians(45.0), 3.5, 1.0), "torque"),
    ],
)
def test_yaw_and_roll_limits_refuse_the_plan_naming_the_joint(plan_3d, joint, limit, text) -> None:
    p = plan_3d
    robot = p.problem.robot
    narrow = replace(robot, frontal=replace(robot.frontal, **{joint: limit}))
    problem = replace(_enforced(p), robot=narrow)
    lat = lateral_plan(problem, p.gait, p.final)
    with pytest.raises(Problem) as exc:
        verify_frontal(problem, p.final, lat, p.mb_final.zmp, p.pose)
    d = exc.value.detail
    assert joint in d and text in d and "3-D legs" in d, d


def test_the_sway_lengthens_the_legs_and_a_shorter_leg_is_refused(plan_3d) -> None:
    p = plan_3d
    lat = lateral_plan(p.problem, p.gait, p.final)
    over = replace(lat, overreach=0.004)
    with pytest.raises(Problem) as exc:
        verify_frontal(_enforced(p), p.final, over, p.mb_final.zmp, p.pose)
    assert "cannot reach its ankle in 3-D" in exc.value.detail


def test_the_3d_legs_knees_bend_less_than_the_sagittal_ones(plan_3d) -> None:
    # the swayed leg is longer in its tilted plane than its sagittal projection
    p = plan_3d
    lat = lateral_plan(p.problem, p.gait, p.final)
    doc = p.document()
    assert (
        doc["diagnostics"]["lateral"]["min_knee_angle_3d"]
        <= doc["diagnostics"]["min_knee_angle"] + 1e-9
    )
    assert lat.joints["left_knee"].min() >= p.problem.robot.knee_min - 1e-6


def test_the_chain_in_3d_plans_its_swings_with_the_3d_leg_length() -> None:
    # The paper's chain alone: planned in the sagittal plane its crossing swings reach
    # forward nearly straight, and in 3-D (the hip inside, the ankle outside) lack 2.7 mm;
    # planned in 3-D the adapter keeps their tilted length within reach (planner.chain.lateral
    # .leg_offsets), and its legs reach every ankle. (Its 3-D knees then enter the safety
    # boundary, which the chain does not plan for: the second stage does, see below.)
    from conftest import CHAIN_REQUEST
    from plans import plan_of

    import planner.api as api
    from planner.chain.lateral_loops import lateral_loops
    from planner.chain.preview import gains_for
    from planner.pipeline.stages import Pending, chain_plan

    sag = plan_of(CHAIN_REQUEST)
    robot = sag.problem.robot
    loops = lateral_loops(robot, robot.frontal, gains_for(sag.problem), sag.gait, sag.final)
    assert loops.overreach > 0.002
    req = api.parse_request({**CHAIN_REQUEST, "plane": "3d", "limits": "enforce"})
    problem = api._problem(req)
    out = chain_plan(problem, req)
    motion = out.warm.motion if isinstance(out, Pending) else out.final
    gait = out.chain.footing.gait if isinstance(out, Pending) else out.gait
    loops = lateral_loops(robot, robot.frontal, gains_for(problem), gait, motion)
    assert loops.overreach == 0.0


def test_the_3d_knees_are_checked_against_the_safety_boundary(plan_3d) -> None:
    # the swayed leg's knee is not where the sagittal plan put it (up to 2 cm in swing):
    # clearance is checked on the 3-D legs' x-z outlines; a knee pushed into the boundary
    # is refused
    from planner.checks.frontal import knee_shifts

    p = plan_3d
    lat = lateral_plan(p.problem, p.gait, p.final)
    shifts = knee_shifts(p.problem.robot, p.pose, lat.knees)
    peak = max(float(np.hypot(*v).max()) for v in shifts.values())
    assert 0.005 < peak < 0.03
    doc = p.document()
    assert doc["diagnostics"]["lateral"]["min_clearance_3d"] >= 0.03 - 1e-6  # the margins
    b = p.problem.boundary
    swing = ~p.final.right.support & (np.abs(p.final.right.x - 0.5 * (b.x0 + b.x1)) < 0.05)
    k = np.flatnonzero(swing)
    assert k.size
    knees = {s: v.copy() for s, v in lat.knees.items()}
    knees["right"][k, 2] = 0.5 * b.top  # the right knee down into the boundary, over it
    knees["right"][k, 0] = 0.5 * (b.x0 + b.x1)
    with pytest.raises(Problem) as exc:
        verify_frontal(_enforced(p), p.final, replace(lat, knees=knees), p.mb_final.zmp, p.pose)
    assert "3-D legs would enter the safety boundary" in exc.value.detail
