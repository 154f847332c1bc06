"""Leg kinematics of the 7-link sagittal model (planner.robot.kinematics).

Reference numbers: HRP-2 half-sitting (jrl-walkgen HRP2Specificities.xml, 2006, and the
plan contract): joints hip -26 deg, knee +50 deg, ankle -24 deg with thigh = shank = 0.30 m and
the ankle 0.105 m above the sole, so the hip is 0.105 + 0.3 cos 24 + 0.3 cos 26 = 0.6487 m high and
0.3 sin 26 - 0.3 sin 24 = 0.009486 m behind the ankle (absolute thigh +26 deg: knee in front of
the hip; absolute shank -24 deg).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from planner.robot.builtin import get_builtin
from planner.robot.kinematics import (
    KinematicsError,
    LegAngles,
    LegJoints,
    Pose,
    angles_from_joints,
    center_of_mass,
    joints_from_angles,
    leg_fk,
    leg_ik,
    link_states,
)
from planner.robot.model import RobotModel

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def hrp2() -> RobotModel:
    return get_builtin("hrp2")


def _reachable_targets(rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    """Random hip and ankle positions with the hip-ankle distance inside (0.02, 0.595) m."""
    hip_x = rng.uniform(-1.0, 1.0, n)
    hip_z = rng.uniform(0.4, 0.8, n)
    d = rng.uniform(0.02, 0.595, n)
    a = rng.uniform(-1.2, 1.2, n)  # direction of the ankle seen from the hip, 0 = straight down
    ankle_x = hip_x + d * np.sin(a)
    ankle_z = hip_z - d * np.cos(a)
    foot = rng.uniform(-0.5, 0.5, n)
    return hip_x, hip_z, ankle_x, ankle_z, foot


def test_ik_fk_round_trip_vectorised(hrp2: RobotModel) -> None:
    rng = np.random.default_rng(1)
    hx, hz, ax, az, foot = _reachable_targets(rng, 2000)
    leg = leg_ik(hrp2, hx, hz, ax, az, foot)
    assert np.shape(leg.thigh) == (2000,)
    knee, ankle = leg_fk(hrp2, hx, hz, leg)
    np.testing.assert_allclose(ankle[0], ax, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ankle[1], az, rtol=0, atol=1e-12)
    # the knee sits on both circles: 0.30 m from the hip and 0.30 m from the ankle
    np.testing.assert_allclose(np.hypot(knee[0] - hx, knee[1] - hz), 0.30, atol=1e-12)
    np.testing.assert_allclose(np.hypot(knee[0] - ax, knee[1] - az), 0.30, atol=1e-12)
    np.testing.assert_array_equal(leg.foot, foot)


def test_knee_always_bends_forward(hrp2: RobotModel) -> None:
    rng = np.random.default_rng(2)
    hx, hz, ax, az, foot = _reachable_targets(rng, 2000)
    leg = leg_ik(hrp2, hx, hz, ax, az, foot)
    j = joints_from_angles(0.0, leg)
    assert np.all(j.knee > 0.0)
    # forward: the knee lies to the front (left when walking right) of the hip->ankle line
    knee, _ = leg_fk(hrp2, hx, hz, leg)
    cross = (ax - hx) * (knee[1] - hz) - (az - hz) * (knee[0] - hx)
    assert np.all(cross > 0.0)


def test_straight_leg_at_full_reach(hrp2: RobotModel) -> None:
    leg = leg_ik(hrp2, 0.0, 0.705, 0.0, 0.105, 0.0)  # exactly 0.60 m: the knee straight
    assert float(leg.thigh) == pytest.approx(0.0, abs=1e-6)
    assert float(leg.shank) == pytest.approx(0.0, abs=1e-6)


def test_half_sitting_joint_angles(hrp2: RobotModel) -> None:
    # Ankle at x = 0, 0.105 m above the sole; hip 0.6487 m high and 0.3 sin26° - 0.3 sin24°
    # behind the ankle (HRP-2 half-sitting, see the module docstring).
    dx = 0.3 * math.sin(26 * DEG) - 0.3 * math.sin(24 * DEG)
    assert dx == pytest.approx(0.0095, abs=5e-5)  # the printed 0.0095 m
    hip_z = 0.105 + 0.3 * math.cos(24 * DEG) + 0.3 * math.cos(26 * DEG)
    assert hip_z == pytest.approx(0.6487, abs=5e-5)
    leg = leg_ik(hrp2, -dx, hip_z, 0.0, 0.105, 0.0)
    assert float(leg.thigh) == pytest.approx(26 * DEG, abs=1e-12)
    assert float(leg.shank) == pytest.approx(-24 * DEG, abs=1e-12)
    j = joints_from_angles(0.0, leg)
    assert float(j.hip) == pytest.approx(-26 * DEG, abs=1e-12)
    assert float(j.knee) == pytest.approx(50 * DEG, abs=1e-12)
    assert float(j.ankle) == pytest.approx(-24 * DEG, abs=1e-12)
    # the knee 0.3 sin 26° in front of the hip, 0.3 cos 26° below it
    knee, ankle = leg_fk(hrp2, -dx, hip_z, leg)
    assert (float(ankle[0]), float(ankle[1])) == pytest.approx((0.0, 0.105), abs=1e-12)
    assert float(knee[0]) == pytest.approx(-dx + 0.3 * math.sin(26 * DEG), abs=1e-12)
    assert float(knee[1]) == pytest.approx(hip_z - 0.3 * math.cos(26 * DEG), abs=1e-12)
    # a wrong x offset changes the angles: the test pins the sign of dx
    other = leg_ik(hrp2, dx, hip_z, 0.0, 0.105, 0.0)
    assert abs(float(other.thigh) - 26 * DEG) > 1e-3


def test_joint_angle_conversion_round_trip() -> None:
    rng = np.random.default_rng(3)
    trunk = rng.normal(size=50)
    leg = LegAngles(rng.normal(size=50), rng.normal(size=50), rng.normal(size=50))
    j = joints_from_angles(trunk, leg)
    np.testing.assert_allclose(j.hip, trunk - leg.thigh, atol=0)
    np.testing.assert_allclose(j.knee, leg.thigh - leg.shank, atol=0)
    np.testing.assert_allclose(j.ankle, leg.shank - leg.foot, atol=0)
    back = angles_from_joints(trunk, LegJoints(j.hip, j.knee, j.ankle))
    for a, b in ((back.thigh, leg.thigh), (back.shank, leg.shank), (back.foot, leg.foot)):
        np.testing.assert_allclose(a, b, atol=1e-14)


def test_out_of_reach_names_the_sample(hrp2: RobotModel) -> None:
    hx = np.zeros(6)
    hz = np.full(6, 0.65)
    ax = np.zeros(6)
    az = np.full(6, 0.105)
    az[3] = 0.0  # 0.65 m from the hip, reach 0.60 m
    with pytest.raises(KinematicsError, match=r"sample 3\b") as ei:
        leg_ik(hrp2, hx, hz, ax, az, np.zeros(6))
    assert "0.6500" in str(ei.value)  # the distance it saw
    assert isinstance(ei.value, ValueError)


def test_out_of_reach_first_bad_sample_and_scalar(hrp2: RobotModel) -> None:
    az = np.full(8, 0.105)
    az[[5, 2, 7]] = -0.1
    with pytest.raises(KinematicsError, match=r"sample 2\b"):
        leg_ik(hrp2, np.zeros(8), np.full(8, 0.65), np.zeros(8), az, np.zeros(8))
    with pytest.raises(KinematicsError, match=r"sample 0\b"):
        leg_ik(hrp2, 0.0, 0.65, 0.7, 0.105, 0.0)


def test_ankle_at_the_hip_rejected(hrp2: RobotModel) -> None:
    # |L_u - L_l| = 0 for HRP-2: the ankle cannot coincide with the hip
    with pytest.raises(KinematicsError, match=r"too close to the hip at sample 1\b"):
        leg_ik(hrp2, np.zeros(2), np.full(2, 0.6), np.array([0.0, 0.0]), np.array([0.3, 0.6]), 0.0)


# CasADi: the same functions on SX symbols ---------------------------------------------
def test_casadi_leg_ik_fk_agree_with_numpy(hrp2: RobotModel) -> None:
    s = ca.SX.sym("s", 5)
    leg = leg_ik(hrp2, s[0], s[1], s[2], s[3], s[4])
    knee, ankle = leg_fk(hrp2, s[0], s[1], leg)
    f = ca.Function(
        "ik_fk", [s], [leg.thigh, leg.shank, leg.foot, knee[0], knee[1], ankle[0], ankle[1]]
    )
    rng = np.random.default_rng(4)
    targets = np.stack(_reachable_targets(rng, 200))
    out = [np.asarray(o).ravel() for o in f.map(200)(targets)]
    leg_n = leg_ik(hrp2, *targets)
    knee_n, ankle_n = leg_fk(hrp2, targets[0], targets[1], leg_n)
    ref = [leg_n.thigh, leg_n.shank, leg_n.foot, knee_n[0], knee_n[1], ankle_n[0], ankle_n[1]]
    for got, want in zip(out, ref, strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_casadi_center_of_mass_agrees_with_numpy(hrp2: RobotModel) -> None:
    s = ca.SX.sym("s", 9)
    pose = Pose(s[0], s[1], s[2], LegAngles(s[3], s[4], s[5]), LegAngles(s[6], s[7], s[8]))
    cx, cz = center_of_mass(hrp2, pose)
    f = ca.Function("com", [s], [cx, cz])
    rng = np.random.default_rng(5)
    for _ in range(50):
        v = rng.uniform(-1.0, 1.0, 9)
        v[1] += 0.6
        got = [float(o) for o in f(v)]
        pose_n = Pose(v[0], v[1], v[2], LegAngles(*v[3:6]), LegAngles(*v[6:9]))
        want = center_of_mass(hrp2, pose_n)
        assert got == pytest.approx([float(want[0]), float(want[1])], abs=1e-12)


def test_center_of_mass_by_hand(hrp2: RobotModel) -> None:
    # Independent sum: each link's CoM r_i = origin + R(phi)(cx, cz), R CCW, mass-weighted.
    rng = np.random.default_rng(6)
    ln = hrp2.links
    for _ in range(20):
        hx, hz, tr, a1, a2, a3, b1, b2, b3 = rng.uniform(-1, 1, 9)

        def at(o: tuple[float, float], phi: float, c: tuple[float, float]) -> np.ndarray:
            rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
            out: np.ndarray = np.array(o) + rot @ np.array(c)
            return out

        total = ln.trunk.mass * at((hx, hz), tr, ln.trunk.com)
        for th, sh, ft in ((a1, a2, a3), (b1, b2, b3)):
            knee = at((hx, hz), th, (0.0, -0.3))
            ankle = at((knee[0], knee[1]), sh, (0.0, -0.3))
            total = total + ln.thigh.mass * at((hx, hz), th, ln.thigh.com)
            total = total + ln.shank.mass * at((knee[0], knee[1]), sh, ln.shank.com)
            total = total + ln.foot.mass * at((ankle[0], ankle[1]), ft, ln.foot.com)
        pose = Pose(hx, hz, tr, LegAngles(a1, a2, a3), LegAngles(b1, b2, b3))
        got = center_of_mass(hrp2, pose)
        assert [float(got[0]), float(got[1])] == pytest.approx(list(total / 56.869), abs=1e-12)


def test_link_states_order_and_origins(hrp2: RobotModel) -> None:
    leg = LegAngles(0.3, -0.2, 0.1)
    pose = Pose(0.1, 0.6, 0.05, leg, LegAngles(-0.1, -0.3, 0.0))
    links = link_states(hrp2, pose)
    assert [ls.name for ls in links] == [
        "trunk",
        "left_thigh",
        "left_shank",
        "left_foot",
        "right_thigh",
        "right_shank",
        "right_foot",
    ]
    knee, ankle = leg_fk(hrp2, 0.1, 0.6, leg)
    assert (links[2].origin_x, links[2].origin_z) == pytest.approx(knee, abs=1e-15)
    assert (links[3].origin_x, links[3].origin_z) == pytest.approx(ankle, abs=1e-15)
    # a point of the foot frame rotates CCW with the foot angle: the toe lifts for phi > 0
    toe = links[3].point(0.1356, -0.105)
    heel = links[3].point(-0.105, -0.105)
    assert toe[1] > heel[1]
