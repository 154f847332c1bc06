"""Joint torques by inverse dynamics (planner.robot.dynamics) against independent references.

References:
- statics by hand: with every acceleration zero, the torque a leg joint applies is the
  gravity moment of the links below it about the joint, minus the moment of the foot's share
  of the ground reaction (the body weight at the ZMP); the link positions are computed here
  from the link lengths with sin/cos, not with planner.robot.kinematics;
- pinocchio's RNEA on a planar 7-link model of the same robot built here (composite root
  joint prismatic x, prismatic z, revolute y at the hip carrying the trunk; revolute-y hip,
  knee and ankle per leg), driven by smooth sinusoidal joint trajectories, with the ground
  reaction (from pinocchio's own centroidal momentum rate) given to RNEA as an external
  force on the supporting foot or feet;
- the CasADi evaluation of the same function, against the numpy one;
- the paper's case (obstacle 0.20 x 0.05 m, conftest.paper_plan): finite torques, the
  standing phase's stance knee against the static value.

Pinocchio's revolute-y positive rotation turns +z toward +x (engineering notes), the opposite
of the contract's counter-clockwise φ: θ_pin = −φ for absolute angles, so a pinocchio joint
coordinate (child θ − parent θ) is the robot's pitch reading (hip = φ_trunk − φ_thigh, ...)
and RNEA's generalized force of that joint is the torque in the robot convention that
planner.robot.dynamics returns.
"""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from planner.robot.builtin import get_builtin
from planner.robot.dynamics import (
    JOINTS,
    joint_torques,
    leg_joint_torques,
    link_accelerations,
    support_weight_terms,
    support_weights,
)
from planner.robot.kinematics import LegAngles, Pose, link_states
from planner.robot.model import Link, RobotModel
from planner.robot.multibody import zmp_terms

G = 9.81
DEG = math.pi / 180.0
HRP2_LIMITS = {"hip": 151.4, "knee": 168.3, "ankle": 131.6}  # N m, hrp2_14 URDF <effort>


@pytest.fixture(scope="module")
def hrp2() -> RobotModel:
    return get_builtin("hrp2")


def zero_acc(n: int = 7) -> list[tuple[float, float, float]]:
    return [(0.0, 0.0, 0.0)] * n


# statics by hand ------------------------------------------------------------------------
def hand_static(robot: RobotModel, hip: tuple[float, float], leg: LegAngles, w: float, p: float):
    """Static (hip, knee, ankle) torques of one leg, robot convention, from hand geometry.

    The joint applies to the links below it the counter-clockwise moment that balances
    their weight and the reaction share w·M·g at (p, 0): M_ccw = Σ m g (c_x − j_x) −
    w M g (p − j_x); the robot's torque (positive increases the joint angle, i.e. turns
    the distal link clockwise) is −M_ccw."""
    ln = robot.links
    lu, ll = robot.thigh_length, robot.shank_length
    hx = hip[0]

    def com_x(ox: float, phi: float, link: Link) -> float:
        return ox + math.cos(phi) * link.com[0] - math.sin(phi) * link.com[1]

    kx = hx + lu * math.sin(leg.thigh)
    ax = kx + ll * math.sin(leg.shank)
    parts = {
        "thigh": (ln.thigh.mass, com_x(hx, leg.thigh, ln.thigh)),
        "shank": (ln.shank.mass, com_x(kx, leg.shank, ln.shank)),
        "foot": (ln.foot.mass, com_x(ax, leg.foot, ln.foot)),
    }
    weight = robot.total_mass * G

    def torque(jx: float, below: tuple[str, ...]) -> float:
        m_ccw = sum(parts[b][0] * G * (parts[b][1] - jx) for b in below) - w * weight * (p - jx)
        return -m_ccw

    return (
        torque(hx, ("thigh", "shank", "foot")),
        torque(kx, ("shank", "foot")),
        torque(ax, ("foot",)),
    )


def one_leg_pose(robot: RobotModel) -> Pose:
    # stance right leg in half-sitting (hip -26, knee 50, ankle -24 deg: thigh 26, shank
    # -24 deg absolute); left leg swinging, foot forward of the hip, knee bent
    return Pose(
        0.02,
        robot.hip_height_nominal,
        0.0,
        LegAngles(0.5, 0.1, 0.2),
        LegAngles(26 * DEG, -24 * DEG, 0.0),
    )


def test_static_one_foot_against_hand_formulas(hrp2: RobotModel) -> None:
    pose = one_leg_pose(hrp2)
    links = link_states(hrp2, pose)
    ankle_x = float(links[-1].origin_x)
    swing_0 = hand_static(hrp2, (0.02, hrp2.hip_height_nominal), pose.left, 0.0, 0.0)
    for p in (ankle_x - 0.08, ankle_x, ankle_x + 0.1):  # anywhere on the sole
        tau = leg_joint_torques(hrp2, links, zero_acc(), p, (0.0, 1.0))
        swing = hand_static(hrp2, (0.02, hrp2.hip_height_nominal), pose.left, 0.0, p)
        stance = hand_static(hrp2, (0.02, hrp2.hip_height_nominal), pose.right, 1.0, p)
        got_l = (tau["left_hip"], tau["left_knee"], tau["left_ankle"])
        got_r = (tau["right_hip"], tau["right_knee"], tau["right_ankle"])
        assert got_l == pytest.approx(swing, rel=1e-12, abs=1e-9)
        assert got_r == pytest.approx(stance, rel=1e-12, abs=1e-9)
        # the swing leg does not feel where the stance foot is pushed
        assert got_l == pytest.approx(swing_0, rel=1e-12)
    # Signs. The hanging swing leg's CoM is in front of the hip: gravity turns it clockwise
    # (back down), the hip holds it with a counter-clockwise moment on the thigh, which
    # decreases hip = φ_trunk − φ_thigh: a negative hip torque, here
    # −g (m_t 0.15 sin .5 + m_s (0.3 sin .5 + 0.15 sin .1) + m_f 0.203) = −8.74 N m.
    tau = leg_joint_torques(hrp2, links, zero_acc(), ankle_x, (0.0, 1.0))
    assert tau["left_hip"] == pytest.approx(-8.74, abs=0.01)
    # The stance ankle: the whole weight M g at p in front of the ankle presses the toe up
    # (counter-clockwise on the foot); the ankle holds the foot with a clockwise moment,
    # which increases ankle = φ_shank − φ_foot: positive, M g (p − x_a) − m_f g (c_f − x_a),
    # so 1 cm of ZMP travel is 0.01 M g = 5.58 N m of ankle torque.
    t0 = leg_joint_torques(hrp2, links, zero_acc(), ankle_x, (0.0, 1.0))["right_ankle"]
    t1 = leg_joint_torques(hrp2, links, zero_acc(), ankle_x + 0.01, (0.0, 1.0))["right_ankle"]
    assert t1 - t0 == pytest.approx(0.01 * hrp2.total_mass * G, rel=1e-12)
    foot = hrp2.links.foot
    assert t0 == pytest.approx(-foot.mass * G * foot.com[0], rel=1e-12)


def test_static_straight_leg_swung_forward_and_back(hrp2: RobotModel) -> None:
    # a straight swing leg turned by phi: forward needs a negative hip torque, back a
    # positive one; the knee holds the shank (CoM 0.15 m down its axis) and the foot (CoM
    # ahead of and below the ankle, turned by phi)
    sh, foot = hrp2.links.shank, hrp2.links.foot
    for phi, sign in ((0.3, -1), (-0.3, 1)):
        pose = Pose(0.0, 0.7, 0.0, LegAngles(phi, phi, phi), LegAngles(0.0, 0.0, 0.0))
        tau = leg_joint_torques(hrp2, link_states(hrp2, pose), zero_acc(), 0.0, (0.0, 1.0))
        assert math.copysign(1.0, tau["left_hip"]) == sign
        ref = hand_static(hrp2, (0.0, 0.7), pose.left, 0.0, 0.0)
        assert tau["left_hip"] == pytest.approx(ref[0], rel=1e-12)
        foot_arm = 0.3 * math.sin(phi) + math.cos(phi) * foot.com[0] - math.sin(phi) * foot.com[1]
        knee = -G * (sh.mass * 0.15 * math.sin(phi) + foot.mass * foot_arm)
        assert tau["left_knee"] == pytest.approx(knee, rel=1e-12)


# pinocchio reference ----------------------------------------------------------------------
class PinModel:
    """The planar 7-link robot in pinocchio; q = [x, z, θ_trunk, hipL, kneeL, ankleL, hipR,
    kneeR, ankleR], θ = −φ."""

    def __init__(self, robot: RobotModel) -> None:
        m = pin.Model()
        root = pin.JointModelComposite()
        for j in (pin.JointModelPX(), pin.JointModelPZ(), pin.JointModelRY()):
            root.addJoint(j)
        j_root = m.addJoint(0, root, pin.SE3.Identity(), "root")
        self._inertia(m, j_root, robot.links.trunk)
        self.ankles: dict[str, int] = {}
        for side, y in (("left", 0.1), ("right", -0.1)):  # lateral offsets: no effect in x-z
            parent, offset = j_root, np.array([0.0, y, 0.0])
            for name, link, length in (
                ("hip", robot.links.thigh, robot.thigh_length),
                ("knee", robot.links.shank, robot.shank_length),
                ("ankle", robot.links.foot, 0.0),
            ):
                parent = m.addJoint(
                    parent, pin.JointModelRY(), pin.SE3(np.eye(3), offset), f"{side}_{name}"
                )
                self._inertia(m, parent, link)
                offset = np.array([0.0, 0.0, -length])
            self.ankles[side] = parent
        self.model, self.data = m, m.createData()
        self.mass = pin.computeTotalMass(m)

    @staticmethod
    def _inertia(m: pin.Model, joint: int, link: Link) -> None:
        lever = np.array([link.com[0], 0.0, link.com[1]])
        m.appendBodyToJoint(
            joint, pin.Inertia(link.mass, lever, np.eye(3) * link.inertia), pin.SE3.Identity()
        )

    def reaction(self, q, v, a) -> tuple[float, float, float]:
        """(F_x, F_z, p): the ground reaction balancing the motion and its ZMP, from the
        centroidal momentum rate (F = dL/dt + m g ẑ; about the CoM c, dK_y = −c_z F_x −
        (p − c_x) F_z for F at (p, 0) with no moment of its own)."""
        dh = pin.computeCentroidalMomentumTimeVariation(self.model, self.data, q, v, a)
        c = pin.centerOfMass(self.model, self.data, q)
        fx, fz = dh.linear[0], dh.linear[2] + self.mass * G
        return float(fx), float(fz), float(c[0] - (dh.angular[1] + c[2] * fx) / fz)

    def rnea(self, q, v, a, shares: dict[str, float]) -> np.ndarray:
        """Generalized forces with the reaction share w F at (p, y_foot, 0) on each foot."""
        fx, fz, p = self.reaction(q, v, a)
        pin.forwardKinematics(self.model, self.data, q)
        fext = [pin.Force.Zero() for _ in range(self.model.njoints)]
        for side, w in shares.items():
            j = self.ankles[side]
            point = np.array([p, self.data.oMi[j].translation[1], 0.0])
            f = w * np.array([fx, 0.0, fz])
            world = pin.Force(f, np.cross(point, f))  # wrench about the world origin
            fext[j] = self.data.oMi[j].actInv(world)  # RNEA wants it in the joint's frame
        return np.array(pin.rnea(self.model, self.data, q, v, a, fext))


def to_pose(q) -> Pose:
    phi_trunk = -q[2]

    def leg(hip, knee, ankle) -> LegAngles:
        thigh = phi_trunk - hip
        shank = thigh - knee
        return LegAngles(thigh, shank, shank - ankle)

    return Pose(q[0], q[1], phi_trunk, leg(*q[3:6]), leg(*q[6:9]))


def sinusoid(robot: RobotModel, seed: int):
    """q(t), v(t), a(t): half-sitting plus sinusoids (0.5-2 Hz) in every coordinate."""
    rng = np.random.default_rng(seed)
    # a stride: left thigh 20 deg forward, right 20 deg back, ankles about 0.3 m apart
    jl = np.array([-46.0, 50.0, -4.0]) * DEG
    jr = np.array([-6.0, 50.0, -44.0]) * DEG
    q0 = np.concatenate([[0.0, robot.hip_height_nominal - 0.03, 0.0], jl, jr])
    amp = rng.uniform(0.05, 0.3, 9) * np.array([0.3, 0.2, 1, 1, 1, 1, 1, 1, 1])
    om = 2 * np.pi * rng.uniform(0.5, 2.0, 9)
    ph = rng.uniform(0, 2 * np.pi, 9)

    def at(t):
        t = np.asarray(t, dtype=float)[..., None]
        s, c = np.sin(om * t + ph), np.cos(om * t + ph)
        return q0 + amp * s, amp * om * c, -amp * om**2 * s

    return at


def fd_accelerations(robot: RobotModel, q_of_t, t: float, h: float = 1e-3):
    """(ẍ, z̈, φ̈) per link by the 5-point central difference of planner.robot.kinematics (4th
    order: truncation ~h^4 f^(6)/90, round-off ~eps/h^2; both below 1e-9 here)."""
    ts = t + h * np.arange(-2, 3)
    links = link_states(robot, to_pose(q_of_t(ts)[0].T))
    wts = np.array([-1.0, 16.0, -30.0, 16.0, -1.0]) / (12 * h * h)
    out = []
    for ls in links:
        cx, cz = ls.com()
        out.append(tuple(float(wts @ np.asarray(y)) for y in (cx, cz, ls.phi)))
    return out


@pytest.fixture(scope="module")
def pm(hrp2: RobotModel) -> PinModel:
    return PinModel(hrp2)


@pytest.mark.parametrize(
    "shares", [{"right": 1.0}, {"left": 1.0}, {"left": 0.3, "right": 0.7}], ids=str
)
def test_agrees_with_pinocchio_rnea(hrp2: RobotModel, pm: PinModel, shares) -> None:
    q_of_t = sinusoid(hrp2, seed=len(shares) + int(10 * shares.get("left", 0)))
    w = (shares.get("left", 0.0), shares.get("right", 0.0))
    worst_root, worst = 0.0, 0.0
    for t in np.linspace(0.0, 1.0, 9):
        q, v, a = (x[0] for x in q_of_t([t]))
        ref = pm.rnea(q, v, a, shares)
        # (a) the reaction balances the whole motion: nothing left for the root joint
        # (forces against M g = 558 N, the moment in N m)
        worst_root = max(worst_root, float(np.abs(ref[:3]).max()))
        links = link_states(hrp2, to_pose(q))
        acc = fd_accelerations(hrp2, q_of_t, t)
        num, den = zmp_terms(links, acc, G)
        tau = leg_joint_torques(hrp2, links, acc, num / den, w)
        got = np.array([tau[k] for k in JOINTS])
        scale = float(np.abs(ref[3:]).max())
        assert scale > 5.0  # a real load, not a trivial zero
        worst = max(worst, float(np.abs(got - ref[3:]).max()) / scale)
    # measured: root 4e-13 (N, N m), joints 5e-10 relative to loads of 50-390 N m
    assert worst_root < 1e-10
    assert worst < 1e-8


def test_sampled_motion_converges_to_pinocchio(hrp2: RobotModel, pm: PinModel) -> None:
    # joint_torques on a sampled motion (second differences, multibody ZMP, split by the
    # ZMP between the ankles): error O(T^2), so halving T quarters it
    q_of_t = sinusoid(hrp2, seed=7)
    errors = []
    for T in (0.01, 0.005):
        t = np.arange(0.0, 1.0 + T / 2, T)
        q, v, a = q_of_t(t)
        pose = to_pose(q.T)
        links = link_states(hrp2, pose)
        lx, rx = np.asarray(links[3].origin_x), np.asarray(links[6].origin_x)
        ls = np.ones(t.shape, bool)
        rs = t > 0.3  # single support on the left, then double support
        tau = joint_torques(hrp2, pose, lx, rx, ls, rs, T)
        err = 0.0
        for k in range(2, len(t) - 2, 5):
            p = pm.reaction(q[k], v[k], a[k])[2]
            wl, wr = support_weights(p, lx[k], rx[k], ls[k], rs[k])
            ref = pm.rnea(q[k], v[k], a[k], {"left": float(wl), "right": float(wr)})
            got = np.array([tau[j][k] for j in JOINTS])
            err = max(err, float(np.abs(got - ref[3:]).max()))
        errors.append(err)
    # measured: 0.052 and 0.0128 N m (loads up to 115 N m), ratio 4.04
    assert errors[1] < 0.02  # N m, at the contract's 5 ms
    assert 3.5 < errors[0] / errors[1] < 4.5


# CasADi -------------------------------------------------------------------------------------
def test_casadi_matches_numpy(hrp2: RobotModel) -> None:
    s = ca.SX.sym("s", 9)
    sa = ca.SX.sym("a", 21)
    sp, swl, swr = ca.SX.sym("p"), ca.SX.sym("wl"), ca.SX.sym("wr")

    def build(v, av, p, wl, wr):
        pose = Pose(v[0], v[1], v[2], LegAngles(v[3], v[4], v[5]), LegAngles(v[6], v[7], v[8]))
        acc = [(av[3 * i], av[3 * i + 1], av[3 * i + 2]) for i in range(7)]
        return leg_joint_torques(hrp2, link_states(hrp2, pose), acc, p, (wl, wr))

    sym = build(s, sa, sp, swl, swr)
    f = ca.Function("tau", [s, sa, sp, swl, swr], [ca.vertcat(*(sym[k] for k in JOINTS))])
    rng = np.random.default_rng(3)
    for _ in range(20):
        v, av = rng.uniform(-0.6, 0.6, 9), rng.uniform(-5, 5, 21)
        p, wl = rng.uniform(-0.1, 0.3), rng.uniform(0, 1)
        num = build(list(v), list(av), p, wl, 1 - wl)
        got = np.array(f(v, av, p, wl, 1 - wl)).ravel()
        assert got == pytest.approx([num[k] for k in JOINTS], rel=1e-12, abs=1e-10)


def test_vectorised_equals_per_sample(hrp2: RobotModel) -> None:
    rng = np.random.default_rng(4)
    n = 6
    v, av = rng.uniform(-0.5, 0.5, (9, n)), rng.uniform(-4, 4, (21, n))
    p, wl = rng.uniform(0, 0.2, n), rng.uniform(0, 1, n)

    def tau(v, av, p, wl):
        pose = Pose(v[0], v[1], v[2], LegAngles(*v[3:6]), LegAngles(*v[6:9]))
        acc = [tuple(av[3 * i : 3 * i + 3]) for i in range(7)]
        return leg_joint_torques(hrp2, link_states(hrp2, pose), acc, p, (wl, 1 - wl))

    whole = tau(v, av, p, wl)
    for k in range(n):
        one = tau(v[:, k], av[:, k], p[k], wl[k])
        for j in JOINTS:
            assert whole[j][k] == pytest.approx(one[j], rel=1e-14, abs=1e-12)


# support weights and bad input ----------------------------------------------------------
def test_support_weights() -> None:
    # ankles at 0.2 (left, rear) and 0.5 (right, front)
    p = np.array([0.2, 0.3, 0.5, 0.6, 0.1, 0.3, 0.3])
    lx = np.full(7, 0.2)
    rx = np.full(7, 0.5)
    ls = np.array([1, 1, 1, 1, 1, 1, 0], bool)
    rs = np.array([1, 1, 1, 1, 1, 0, 1], bool)
    wl, wr = support_weights(p, lx, rx, ls, rs)
    # 0.3 is a third of the way from the rear ankle: the rear foot carries 2/3
    assert wl == pytest.approx([1.0, 2 / 3, 0.0, 0.0, 1.0, 1.0, 0.0])
    assert wr == pytest.approx([0.0, 1 / 3, 1.0, 1.0, 0.0, 0.0, 1.0])
    # the same with the left foot in front
    wl2, _ = support_weights(p, rx, lx, ls, rs)
    assert wl2[:4] == pytest.approx(wr[:4])
    # ankles side by side: half each, wherever the ZMP is
    wl3, wr3 = support_weights(
        np.array([0.0, 0.05]), np.zeros(2), np.zeros(2), *[np.ones(2, bool)] * 2
    )
    assert list(wl3) == [0.5, 0.5] and list(wr3) == [0.5, 0.5]
    # floats work too
    assert support_weights(0.35, 0.2, 0.5, True, True) == pytest.approx((0.5, 0.5))


def test_support_weight_terms_affine_and_symbolic() -> None:
    # the unclipped shares a + b p: the same as support_weights wherever the ZMP lies
    # between the ankles, a foot "pulling" (share < 0) beyond them; on a CasADi ZMP symbol
    lx, rx = np.array([0.2, 0.2, 0.0, 0.4]), np.array([0.5, 0.5, 0.0, 0.1])
    ls, rs = np.ones(4, bool), np.array([1, 1, 1, 0], bool)
    a_l, b_l, a_r, b_r = support_weight_terms(lx, rx, ls, rs)
    p = np.array([0.3, 0.6, 0.1, 0.35])
    assert a_l + b_l * p == pytest.approx([2 / 3, -1 / 3, 0.5, 1.0])
    assert a_r + b_r * p == pytest.approx([1 / 3, 4 / 3, 0.5, 0.0])
    wl, wr = support_weights(p, lx, rx, ls, rs)
    assert wl == pytest.approx([2 / 3, 0.0, 0.5, 1.0]) and wr == pytest.approx([1 / 3, 1, 0.5, 0])
    sp = ca.SX.sym("p")
    f = ca.Function("w", [sp], [a_l[0] + b_l[0] * sp, a_r[0] + b_r[0] * sp])
    assert [float(v) for v in f(0.45)] == pytest.approx([1 / 6, 5 / 6])


def test_bad_input(hrp2: RobotModel) -> None:
    with pytest.raises(ValueError, match="no foot bears weight at sample 1"):
        support_weights(
            np.zeros(3),
            np.zeros(3),
            np.ones(3),
            np.array([1, 0, 1], bool),
            np.array([0, 0, 1], bool),
        )
    with pytest.raises(ValueError, match="mismatched shapes"):
        support_weights(np.zeros(3), np.zeros(4), np.ones(3), np.ones(3, bool), np.ones(3, bool))
    links = link_states(hrp2, one_leg_pose(hrp2))
    with pytest.raises(ValueError, match="7 links"):
        leg_joint_torques(hrp2, links[:6], zero_acc(6), 0.0, (0.0, 1.0))
    with pytest.raises(ValueError, match="7 links"):
        leg_joint_torques(hrp2, links[::-1], zero_acc(), 0.0, (0.0, 1.0))
    other = replace(hrp2, links=replace(hrp2.links, foot=replace(hrp2.links.foot, mass=3.0)))
    with pytest.raises(ValueError, match="link left_foot is not hrp2's"):
        leg_joint_torques(other, links, zero_acc(), 0.0, (0.0, 1.0))
    with pytest.raises(ValueError, match="x_ddot"):
        leg_joint_torques(hrp2, links, [(0.0, 0.0)] * 7, 0.0, (0.0, 1.0))  # type: ignore[list-item]
    with pytest.raises(ValueError, match="mismatched shapes"):
        leg_joint_torques(hrp2, links, zero_acc(), np.zeros(4), (np.zeros(5), np.ones(5)))
    # a sampled motion with a foot track one sample short
    n = 20
    q = np.tile(np.array([0, 0.65, 0, -0.45, 0.87, -0.42, -0.45, 0.87, -0.42]), (n, 1))
    pose = to_pose(q.T)
    ones = np.ones(n, bool)
    with pytest.raises(ValueError, match="one value per sample"):
        joint_torques(hrp2, pose, np.zeros(n - 1), np.zeros(n), ones, ones, 0.005)
    with pytest.raises(ValueError, match="4 samples"):
        short = to_pose(q[:3].T)
        joint_torques(hrp2, short, np.zeros(3), np.zeros(3), ones[:3], ones[:3], 0.005)


def test_standing_still_sampled(hrp2: RobotModel) -> None:
    # a sampled motion that does not move: static torques, reaction split half and half
    n = 10
    q = np.tile(np.array([0, 0.65, 0, -0.45, 0.87, -0.42, -0.45, 0.87, -0.42]), (n, 1))
    pose = to_pose(q.T)
    links = link_states(hrp2, pose)
    ax = np.asarray(links[3].origin_x)
    ones = np.ones(n, bool)
    tau = joint_torques(hrp2, pose, ax, ax, ones, ones, 0.005)
    acc = link_accelerations(links, 0.005)
    assert max(float(np.abs(c).max()) for a in acc for c in a) < 1e-9
    num, den = zmp_terms(links, acc, G)
    p = float((num / den)[0])
    leg = LegAngles(
        *(float(x) for x in (pose.left.thigh[0], pose.left.shank[0], pose.left.foot[0]))
    )
    ref = hand_static(hrp2, (0.0, 0.65), leg, 0.5, p)
    for side in ("left", "right"):
        got = [tau[f"{side}_{j}"] for j in ("hip", "knee", "ankle")]
        assert np.allclose(got, np.array(ref)[:, None], rtol=1e-9, atol=1e-7)


# the paper's case ---------------------------------------------------------------------------
def test_paper_case_torques(paper_plan) -> None:
    p = paper_plan
    robot = p.problem.robot
    m = p.final
    T = p.problem.sample_time
    tau = joint_torques(robot, p.pose, m.left.x, m.right.x, m.left.support, m.right.support, T)
    lines = []
    for j in JOINTS:
        assert np.all(np.isfinite(tau[j]))
        peak = float(np.abs(tau[j]).max())
        lim = HRP2_LIMITS[j.split("_")[1]]
        lines.append(
            f"{j}: peak {peak:.1f} N m at t = {m.t[np.abs(tau[j]).argmax()]:.3f} s, "
            f"{peak / lim:.2f} of {lim}"
        )
    print("\n" + "\n".join(lines))
    # Standing still at both ends (both feet down, the hip creeping at < 1 mm/s): every leg
    # joint carries the static load computed by hand from the pose, the body weight at the
    # multibody ZMP split half and half (feet side by side). Measured: within 0.006 N m
    # (knees about -28.3 N m).
    for k in (20, len(m.t) - 20):
        assert m.left.support[k] and m.right.support[k]
        assert abs(m.hip_x[k + 1] - m.hip_x[k - 1]) / (2 * T) < 1e-3
        zmp = float(p.mb_final.zmp[k])
        w = support_weights(zmp, m.left.x[k], m.right.x[k], True, True)
        assert w == pytest.approx((0.5, 0.5))
        for side in ("left", "right"):
            leg = getattr(p.pose, side)
            angles = LegAngles(float(leg.thigh[k]), float(leg.shank[k]), float(leg.foot[k]))
            ref = hand_static(robot, (float(p.pose.hip_x[k]), 0.0), angles, 0.5, zmp)
            got = [tau[f"{side}_{j}"][k] for j in ("hip", "knee", "ankle")]
            assert got == pytest.approx(ref, abs=0.05)
            assert -35.0 < got[1] < -20.0  # the knees hold the crouch: a real load
