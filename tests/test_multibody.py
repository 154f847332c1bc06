"""Multibody ZMP (planner.robot.multibody) against an independent rigid-body library: pinocchio.

The reference is a planar 7-link model of the same robot built here in pinocchio: a composite
root joint (prismatic x, prismatic z, revolute y) at the hip carrying the trunk, and per leg
revolute-y hip, knee and ankle joints. Each link carries its mass at its CoM with the sagittal
inertia about the CoM (3-D inertia diag(I, I, I): only the y component matters in the plane).

Two traps (noted in the project's engineering notes, pinocchio issue 1286):
- inertia attached to the universe (joint 0) is ignored, so the model is rooted with a real
  joint instead of gluing a foot to the universe;
- pinocchio's revolute-y positive rotation turns +z toward +x, the opposite of the contract's
  counter-clockwise x-right/z-up angles: theta_pin = -phi for absolute angles. A pinocchio
  joint coordinate (child theta minus parent theta) then equals the robot's pitch reading
  (hip = phi_trunk - phi_thigh, ...).

ZMP from the centroidal momentum rate (h_dot = [dL/dt, dK/dt] about the CoM c, world axes):
the ground reaction is F = dL/dt + m g z_hat (Newton); about c, the only external moment is
that of F applied at the ZMP p = (p_x, 0, 0) with no y moment of its own, so
dK_y = ((p - c) x F)_y = (p_z - c_z) F_x - (p_x - c_x) F_z = -c_z F_x - (p_x - c_x) F_z, i.e.
    p_x = c_x - (dK_y + c_z F_x) / F_z.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from planner.robot.builtin import get_builtin
from planner.robot.kinematics import LegAngles, Pose, center_of_mass, leg_fk, link_states
from planner.robot.model import Link, RobotModel
from planner.robot.multibody import multibody, second_derivative, zmp_terms

G = 9.81
DEG = math.pi / 180.0
LINK_ORDER = ["trunk", "left_thigh", "left_shank", "left_foot", "right_thigh", "right_shank"]
LINK_ORDER += ["right_foot"]


class PinModel:
    """The planar 7-link robot in pinocchio; q = [x, z, theta_trunk, hipL, kneeL, ankleL,
    hipR, kneeR, ankleR] (pinocchio convention, theta = -phi)."""

    def __init__(self, robot: RobotModel) -> None:
        m = pin.Model()
        root = pin.JointModelComposite()
        root.addJoint(pin.JointModelPX())
        root.addJoint(pin.JointModelPZ())
        root.addJoint(pin.JointModelRY())
        j_root = m.addJoint(0, root, pin.SE3.Identity(), "root")
        self.links: dict[str, tuple[int, Link]] = {}
        self._body(m, "trunk", j_root, robot.links.trunk)
        for side, y in (("left", 0.095), ("right", -0.095)):  # lateral offsets: irrelevant in x-z
            j_hip = m.addJoint(j_root, pin.JointModelRY(), _at(0.0, y, 0.0), f"{side}_hip")
            self._body(m, f"{side}_thigh", j_hip, robot.links.thigh)
            j_knee = m.addJoint(
                j_hip, pin.JointModelRY(), _at(0.0, 0.0, -robot.thigh_length), f"{side}_knee"
            )
            self._body(m, f"{side}_shank", j_knee, robot.links.shank)
            j_ankle = m.addJoint(
                j_knee, pin.JointModelRY(), _at(0.0, 0.0, -robot.shank_length), f"{side}_ankle"
            )
            self._body(m, f"{side}_foot", j_ankle, robot.links.foot)
        self.model = m
        self.data = m.createData()
        assert m.nq == 9 and m.nv == 9

    def _body(self, m: pin.Model, name: str, joint: int, link: Link) -> None:
        lever = np.array([link.com[0], 0.0, link.com[1]])
        m.appendBodyToJoint(
            joint, pin.Inertia(link.mass, lever, np.eye(3) * link.inertia), pin.SE3.Identity()
        )
        self.links[name] = (joint, link)

    def zmp(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[float, float, float]:
        """(p_x, F_z, c_x) from computeCentroidalMomentumTimeVariation."""
        dh = pin.computeCentroidalMomentumTimeVariation(self.model, self.data, q, v, a)
        c = pin.centerOfMass(self.model, self.data, q)
        mass = pin.computeTotalMass(self.model)
        fx = dh.linear[0]
        fz = dh.linear[2] + mass * G
        return float(c[0] - (dh.angular[1] + c[2] * fx) / fz), float(fz), float(c[0])

    def link_accelerations(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray
    ) -> dict[str, tuple[float, float, float]]:
        """Per link (x_ddot, z_ddot of the CoM, phi_ddot), exact, in the contract's convention."""
        pin.forwardKinematics(self.model, self.data, q, v, a)
        out = {}
        for name, (joint, link) in self.links.items():
            acc = pin.getFrameClassicalAcceleration(
                self.model,
                self.data,
                joint,
                _at(link.com[0], 0.0, link.com[1]),
                pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
            )
            out[name] = (float(acc.linear[0]), float(acc.linear[2]), -float(acc.angular[1]))
        return out

    def link_coms(self, q: np.ndarray) -> dict[str, tuple[float, float]]:
        pin.forwardKinematics(self.model, self.data, q)
        out = {}
        for name, (joint, link) in self.links.items():
            p = self.data.oMi[joint].act(np.array([link.com[0], 0.0, link.com[1]]))
            out[name] = (float(p[0]), float(p[2]))
        return out


def _at(x: float, y: float, z: float) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([x, y, z]))


def to_pose(q: np.ndarray) -> Pose:
    """pinocchio q -> the contract's Pose (absolute CCW angles, phi = -theta)."""
    phi_trunk = -q[2]

    def leg(hip: float, knee: float, ankle: float) -> LegAngles:
        thigh = phi_trunk - hip  # hip = phi_trunk - phi_thigh
        shank = thigh - knee
        return LegAngles(thigh, shank, shank - ankle)

    return Pose(q[0], q[1], phi_trunk, leg(*q[3:6]), leg(*q[6:9]))


def half_sitting_q(robot: RobotModel) -> np.ndarray:
    # hip -26, knee +50, ankle -24 deg (HRP-2 half-sitting); hip 0.6487 m high
    j = np.array([-26.0, 50.0, -24.0]) * DEG
    return np.concatenate([[0.0, robot.hip_height_nominal, 0.0], j, j])


def random_states(
    rng: np.random.Generator, robot: RobotModel, n: int
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    out: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for _ in range(n):
        q = half_sitting_q(robot) + rng.uniform(-0.5, 0.5, 9)
        v = rng.uniform(-1.5, 1.5, 9)
        a = rng.uniform(-3.0, 3.0, 9)
        out.append((q, v, a))
    return out


@pytest.fixture(scope="module")
def hrp2() -> RobotModel:
    return get_builtin("hrp2")


@pytest.fixture(scope="module")
def pm(hrp2: RobotModel) -> PinModel:
    return PinModel(hrp2)


def planner_zmp(
    robot: RobotModel, pose: Pose, acc: dict[str, tuple[float, float, float]]
) -> tuple[float, float]:
    links = link_states(robot, pose)
    assert [ls.name for ls in links] == LINK_ORDER
    num, den = zmp_terms(links, [acc[ls.name] for ls in links], G)
    return float(num / den), float(den)


def test_total_mass_and_com_positions(hrp2: RobotModel, pm: PinModel) -> None:
    assert pin.computeTotalMass(pm.model) == pytest.approx(56.869, abs=1e-12)
    rng = np.random.default_rng(10)
    for q, _, _ in random_states(rng, hrp2, 50):
        pose = to_pose(q)
        c_pin = pin.centerOfMass(pm.model, pm.data, q)
        cx, cz = center_of_mass(hrp2, pose)
        assert (float(cx), float(cz)) == pytest.approx((c_pin[0], c_pin[2]), abs=1e-12)
        coms = pm.link_coms(q)
        for ls in link_states(hrp2, pose):
            assert tuple(float(c) for c in ls.com()) == pytest.approx(coms[ls.name], abs=1e-12)
        # the joints too: knee and ankle positions from leg_fk
        for side, j_knee in (("left", 3), ("right", 6)):
            leg = pose.left if side == "left" else pose.right
            knee, ankle = leg_fk(hrp2, pose.hip_x, pose.hip_z, leg)
            pk = pm.data.oMi[j_knee].translation
            pa = pm.data.oMi[j_knee + 1].translation
            assert (float(knee[0]), float(knee[1])) == pytest.approx((pk[0], pk[2]), abs=1e-12)
            assert (float(ankle[0]), float(ankle[1])) == pytest.approx((pa[0], pa[2]), abs=1e-12)


def test_half_sitting_com_height(hrp2: RobotModel, pm: PinModel) -> None:
    # 0.814 m in half-sitting (HRP-2 cart-table zc), from pinocchio's own CoM
    c = pin.centerOfMass(pm.model, pm.data, half_sitting_q(hrp2))
    assert c[2] == pytest.approx(0.814, abs=1e-6)


def test_zmp_agrees_with_pinocchio_random_states(hrp2: RobotModel, pm: PinModel) -> None:
    rng = np.random.default_rng(11)
    worst = 0.0
    for q, v, a in random_states(rng, hrp2, 200):
        p_pin, fz_pin, _ = pm.zmp(q, v, a)
        assert fz_pin > 0.3 * 56.869 * G  # a sane contact force for these ranges
        p, den = planner_zmp(hrp2, to_pose(q), pm.link_accelerations(q, v, a))
        assert den == pytest.approx(fz_pin, rel=1e-12)
        worst = max(worst, abs(p - p_pin))
    print(f"multibody ZMP vs pinocchio, 200 random states: max |dp| = {worst:.2e} m")
    assert worst < 1e-9


def test_zmp_at_rest_is_com(hrp2: RobotModel, pm: PinModel) -> None:
    q = half_sitting_q(hrp2)
    zero = np.zeros(9)
    p_pin, fz, cx = pm.zmp(q, zero, zero)
    assert fz == pytest.approx(56.869 * G, rel=1e-12)
    assert p_pin == pytest.approx(cx, abs=1e-15)
    p, _ = planner_zmp(hrp2, to_pose(q), pm.link_accelerations(q, zero, zero))
    assert p == pytest.approx(cx, abs=1e-12)


def test_sign_of_the_inertia_term(hrp2: RobotModel) -> None:
    """A pure trunk rotation with phi_ddot > 0 (pitching back, CCW) moves the ZMP forward.

    Trunk CoM put at the hip, so only the rotational inertia acts: p_x - c_x = I phi_ddot / F_z.
    The legs and the hip stay still: the hip joint accelerates with the trunk."""
    robot = replace(
        hrp2, links=replace(hrp2.links, trunk=Link(hrp2.links.trunk.mass, (0.0, 0.0), 2.0))
    )
    pmr = PinModel(robot)
    q = half_sitting_q(robot)
    phi_dd = 1.5
    a = np.zeros(9)
    a[2] = -phi_dd  # theta = -phi
    a[3] = a[6] = phi_dd  # hip = phi_trunk - phi_thigh: thighs keep their absolute angle
    v = np.zeros(9)
    p_pin, fz, cx = pmr.zmp(q, v, a)
    assert fz == pytest.approx(56.869 * G, rel=1e-12)
    assert p_pin - cx == pytest.approx(2.0 * phi_dd / fz, rel=1e-12)
    assert p_pin > cx  # forward
    acc = pmr.link_accelerations(q, v, a)
    assert acc["trunk"] == pytest.approx((0.0, 0.0, phi_dd), abs=1e-12)
    assert acc["left_thigh"] == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    p, _ = planner_zmp(robot, to_pose(q), acc)
    assert p == pytest.approx(p_pin, abs=1e-12)
    # the wrong sign would put it behind by twice the term
    assert abs((cx - 2.0 * phi_dd / fz) - p_pin) > 1e-3


def test_sign_of_the_inertia_term_with_the_real_trunk(hrp2: RobotModel) -> None:
    """Same motion, real trunk CoM: changing only the trunk inertia by dI moves pinocchio's ZMP
    by dI phi_ddot / F_z (forward for phi_ddot > 0), and the planner's formula by the same."""
    q = half_sitting_q(hrp2)
    a = np.zeros(9)
    a[2], a[3], a[6] = -1.0, 1.0, 1.0
    v = np.zeros(9)
    res = []
    for inertia in (0.0, 1.0):
        robot = replace(
            hrp2, links=replace(hrp2.links, trunk=replace(hrp2.links.trunk, inertia=inertia))
        )
        pmr = PinModel(robot)
        p_pin, fz, _ = pmr.zmp(q, v, a)
        p, _ = planner_zmp(robot, to_pose(q), pmr.link_accelerations(q, v, a))
        res.append((p_pin, p, fz))
    (p0_pin, p0, fz), (p1_pin, p1, _) = res
    assert p1_pin - p0_pin == pytest.approx(1.0 / fz, rel=1e-9)
    assert p1 - p0 == pytest.approx(1.0 / fz, rel=1e-9)


def test_multibody_on_sampled_motion_matches_pinocchio(hrp2: RobotModel, pm: PinModel) -> None:
    """planner.robot.multibody (finite differences of sampled link motion) on a smooth joint
    trajectory vs pinocchio's exact ZMP: the second-order scheme's error is O(T^2)."""
    T = 0.002
    t = np.arange(200) * T
    rng = np.random.default_rng(12)
    q0 = half_sitting_q(hrp2)
    amp = rng.uniform(-0.2, 0.2, 9)
    w = rng.uniform(2.0, 6.0, 9)
    qs = q0[None, :] + amp * np.sin(w * t[:, None])
    vs = amp * w * np.cos(w * t[:, None])
    acs = -amp * w * w * np.sin(w * t[:, None])
    pose = to_pose(qs.T)
    mb = multibody(hrp2, pose, T)
    p_pin = np.array([pm.zmp(qs[k], vs[k], acs[k])[0] for k in range(t.size)])
    err = np.abs(mb.zmp - p_pin)
    print(f"multibody() with finite differences vs pinocchio: max {err.max():.2e} m")
    assert float(err.max()) < 1e-4  # the one-sided ends
    assert float(err[1:-1].max()) < 5e-6
    c = np.array([pin.centerOfMass(pm.model, pm.data, qs[k]) for k in range(t.size)])
    np.testing.assert_allclose(mb.cog_x, c[:, 0], atol=1e-12)
    np.testing.assert_allclose(mb.cog_z, c[:, 2], atol=1e-12)


def test_multibody_cog_at_rest_equals_center_of_mass(hrp2: RobotModel) -> None:
    n = 10
    leg_l = LegAngles(np.full(n, 0.4), np.full(n, -0.3), np.full(n, 0.05))
    leg_r = LegAngles(np.full(n, 0.1), np.full(n, -0.2), np.full(n, 0.0))
    pose = Pose(np.full(n, 0.2), np.full(n, 0.62), np.full(n, 0.1), leg_l, leg_r)
    mb = multibody(hrp2, pose, 0.005)
    one = Pose(0.2, 0.62, 0.1, LegAngles(0.4, -0.3, 0.05), LegAngles(0.1, -0.2, 0.0))
    cx, cz = center_of_mass(hrp2, one)
    np.testing.assert_allclose(mb.cog_x, cx, atol=1e-14)
    np.testing.assert_allclose(mb.cog_z, cz, atol=1e-14)
    np.testing.assert_allclose(mb.zmp, cx, atol=1e-9)  # static: ZMP under the CoG
    np.testing.assert_allclose(mb.fz, 56.869 * G, rtol=1e-12)


def test_second_derivative_exact_on_cubic() -> None:
    T = 0.005
    t = np.arange(30) * T
    c = (0.3, -1.2, 4.0, -7.5)  # y = c0 + c1 t + c2 t^2 + c3 t^3
    y = c[0] + c[1] * t + c[2] * t**2 + c[3] * t**3
    want = 2 * c[2] + 6 * c[3] * t
    got = second_derivative(y, T)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)  # round-off of 1/T^2 only
    # along axis 0 of a 2-D array, column by column
    both = second_derivative(np.stack([y, 2 * y], axis=1), T)
    np.testing.assert_allclose(both[:, 1], 2 * want, rtol=0, atol=2e-6)
    # a quartic is not exact at the ends: the scheme is only second order there
    q4 = second_derivative(t**4, T)
    assert abs(q4[0] - 0.0) > 1e-6
    np.testing.assert_allclose(q4[1:-1], 12 * t[1:-1] ** 2 + 2 * T**2, rtol=1e-6, atol=1e-9)


def test_second_derivative_bad_input() -> None:
    with pytest.raises(ValueError):
        second_derivative(np.zeros(3), 0.005)
