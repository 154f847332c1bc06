"""The second stage's node rows (planner.optimisation.rows) take the robot as numbers (r):
evaluated with a robot's numbers they are that robot's multibody ZMP, joint angles, speeds,
torques, reach, outline points and soles, as the planner's numeric code computes them on
the robot model itself (HRP-2, Talos, the packaged URDF biped)."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

from planner.optimisation.rows import (
    JOINTS,
    N_NUMBERS,
    NUMBERS,
    clearance_block,
    floor_block,
    limit_block,
    numbers,
    pose_of,
)
from planner.robot.builtin import get_builtin
from planner.robot.dynamics import leg_joint_torques
from planner.robot.kinematics import joints_from_angles, link_states
from planner.robot.model import G, RobotModel, hrp2
from planner.robot.multibody import zmp_terms
from planner.robot.urdf import LegJoints, UrdfSpec, reduce_urdf

T = 0.005


def _robots() -> dict[str, RobotModel]:
    text = resources.files("planner").joinpath("data/biped.urdf").read_text()
    legs = {
        s: LegJoints(
            f"{s}_hip_pitch",
            f"{s}_knee",
            f"{s}_ankle_pitch",
            hip_yaw=f"{s}_hip_yaw",
            hip_roll=f"{s}_hip_roll",
            ankle_roll=f"{s}_ankle_roll",
        )
        for s in ("left", "right")
    }
    biped = reduce_urdf(text, UrdfSpec(left=legs["left"], right=legs["right"]))
    return {"hrp2": hrp2(), "talos": get_builtin("talos"), "biped": biped}


def _poses(robot: RobotModel, seed: int) -> np.ndarray:
    """Three consecutive samples (3, 9) of a bent-knee stance with a little motion."""
    rng = np.random.default_rng(seed)
    h = robot.hip_height_nominal
    y0 = np.array(
        [0.0, h, 0.02, -0.06, robot.ankle_height + 0.03, 0.05, 0.08, robot.ankle_height, 0.0]
    )
    step = 0.002 * rng.standard_normal(9)
    return np.stack([y0 - step, y0, y0 + step + 0.0005 * rng.standard_normal(9)])


def test_numbers_layout() -> None:
    r = numbers(hrp2(), T, 0.01, 2.0, 0.04)
    assert r.shape == (N_NUMBERS,) == (len(NUMBERS),)
    assert dict(zip(NUMBERS, r, strict=True))["T"] == T
    assert dict(zip(NUMBERS, r, strict=True))["w_lift dt"] == pytest.approx(0.08)


@pytest.mark.parametrize("name", ["hrp2", "talos", "biped"])
def test_limit_rows_are_the_robots_own_numbers(name: str) -> None:
    robot = _robots()[name]
    y = _poses(robot, 1)
    p = np.array([0.3, -2.0, 0.7, 2.0, -0.08, 0.12])
    fun, labels = limit_block()
    rows, cost = (
        np.asarray(v).ravel() for v in fun(y.reshape(-1), p, numbers(robot, T, 0.01, 2.0, 0.04))
    )
    poses = [pose_of(robot, yk) for yk in y]
    links = [link_states(robot, ps) for ps in poses]
    acc = []
    for i in range(7):
        c = [ls[i].com() for ls in links]
        acc.append(
            tuple(
                (v[2] - 2 * v[1] + v[0]) / T**2
                for v in (
                    [c[d][0] for d in range(3)],
                    [c[d][1] for d in range(3)],
                    [links[d][i].phi for d in range(3)],
                )
            )
        )
    num, den = zmp_terms(links[1], acc, G)
    mg = robot.total_mass * G
    zmp = num / den
    lab = np.asarray(labels)
    np.testing.assert_allclose(
        rows[lab == "zmp"], [(num - p[4] * den) / mg, (p[5] * den - num) / mg], rtol=1e-10
    )
    q = [
        [
            getattr(joints_from_angles(ps.trunk, leg), j)
            for leg in (ps.left, ps.right)
            for j in JOINTS
        ]
        for ps in poses
    ]
    np.testing.assert_allclose(rows[lab == "joint range"], q[1], rtol=1e-10)
    speeds = (np.asarray(q[2]) - np.asarray(q[0])) / (2 * T)
    caps = robot.speed_limits
    assert caps is not None
    np.testing.assert_allclose(
        rows[lab == "joint speed"],
        speeds / np.array([getattr(caps, j) for j in JOINTS] * 2),
        rtol=1e-9,
    )
    tau = leg_joint_torques(robot, links[1], acc, zmp, (p[0] + p[1] * zmp, p[2] + p[3] * zmp))
    tcaps = robot.torque_limits
    assert tcaps is not None
    want = [tau[f"{s}_{j}"] / getattr(tcaps, j) for s in ("left", "right") for j in JOINTS]
    np.testing.assert_allclose(rows[lab == "joint torque"], want, rtol=1e-9)
    reach = [(y[1, 3 + 3 * i] - y[1, 0]) ** 2 + (y[1, 4 + 3 * i] - y[1, 1]) ** 2 for i in (0, 1)]
    np.testing.assert_allclose(rows[lab == "reach"], reach, rtol=1e-12)
    lift = np.array([y[1, 4], y[1, 7]]) - robot.ankle_height
    want_cost = 0.01 * 0.04 * np.sum(speeds**2) + 2.0 * 0.04 * np.sum(lift**2)
    assert float(cost[0]) == pytest.approx(want_cost, rel=1e-10)


def test_a_robot_without_limits_gives_zero_speed_and_torque_rows() -> None:
    from dataclasses import replace

    robot = replace(hrp2(), speed_limits=None, torque_limits=None)
    fun, labels = limit_block()
    y = _poses(robot, 2)
    rows = np.asarray(
        fun(y.reshape(-1), np.zeros(6), numbers(robot, T, 0.01, 2.0, 0.04))[0]
    ).ravel()
    lab = np.asarray(labels)
    assert not rows[(lab == "joint speed") | (lab == "joint torque")].any()
    assert rows[lab == "joint range"].any()


@pytest.mark.parametrize("name", ["hrp2", "talos", "biped"])
def test_clearance_and_floor_rows_are_the_robots_points(name: str) -> None:
    robot = _robots()[name]
    y = _poses(robot, 3)[1]
    r = numbers(robot, T, 0.01, 2.0, 0.04)
    ls = link_states(robot, pose_of(robot, y))
    fun, labels = floor_block()
    got = np.asarray(fun(y, np.zeros(0), r)[0]).ravel()
    want = [
        ls[3 + 3 * leg].point(px, -robot.ankle_height)[1]
        for leg in (0, 1)
        for px in (-robot.foot.heel, robot.foot.toe)
    ]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    fun, labels = clearance_block()
    p = np.tile([0.6, 0.8, 0.3, 0.01, -0.02], len(labels))
    got = np.asarray(fun(y, p, r)[0]).ravel()
    shank = ls[2]  # the first leg's shank: its points are rows 1-2 (thigh first)
    px, pz = shank.point(0.01, -0.02)
    assert got[1] == pytest.approx(0.6 * px + 0.8 * pz - 0.3, rel=1e-12)
