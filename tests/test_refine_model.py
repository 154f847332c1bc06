"""The refinement's model code on CasADi symbols agrees with the numpy evaluation.

planner.refine builds its NLP from the same functions the analytic planner evaluates on
numpy arrays (planner.kinematics, planner.multibody), called on CasADi SX symbols. Here
both evaluations are compared on random states, to 1e-12:
- leg forward kinematics (knee, ankle), every link's CoM, the whole-body CoM;
- the multibody ZMP terms (numerator, denominator) for given link accelerations;
- the refinement's node functions on its own coordinates (hip, trunk, ankles, feet):
  the leg inverse kinematics, outline points, joint angles and sole heights, and the
  multibody ZMP by second differences of three samples, against planner.motion.legs
  and planner.multibody.multibody on the same samples.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from planner.kinematics import (
    LegAngles,
    Pose,
    center_of_mass,
    frame_point,
    joints_from_angles,
    leg_fk,
    link_states,
)
from planner.motion import FootTrack, Motion, legs
from planner.multibody import multibody, zmp_terms
from planner.refine.constraints import (
    convex_parts,
    geometry_function,
    geometry_points,
    zmp_function,
)
from planner.robot import G, get_builtin

ROBOT = get_builtin("hrp2")
RNG = np.random.default_rng(20240607)


def random_q(n: int) -> np.ndarray:
    """(9, n) plausible coordinates: hip, trunk, then both legs' link angles."""
    q = np.empty((9, n))
    q[0] = RNG.uniform(-0.5, 1.5, n)
    q[1] = RNG.uniform(0.45, 0.75, n)
    q[2] = RNG.uniform(-0.3, 0.3, n)
    for k in (3, 6):
        q[k] = RNG.uniform(-1.2, 1.2, n)  # thigh
        q[k + 1] = q[k] - RNG.uniform(0.2, 2.4, n)  # shank: knee bent
        q[k + 2] = RNG.uniform(-0.8, 0.8, n)  # foot
    return q


def pose_of(q) -> Pose:
    """The pose from (hip x, z, trunk, then thigh, shank, foot angles of both legs)."""
    return Pose(q[0], q[1], q[2], LegAngles(q[3], q[4], q[5]), LegAngles(q[6], q[7], q[8]))


def symbolic(fn_outputs) -> ca.Function:
    q = ca.SX.sym("q", 9)
    outs = fn_outputs(pose_of([q[i] for i in range(9)]))
    return ca.Function("f", [q], [ca.vertcat(*outs)])


def test_kinematics_numpy_and_casadi_agree():
    def kin(pose: Pose) -> list:
        out = []
        for leg in (pose.left, pose.right):
            knee, ankle = leg_fk(ROBOT, pose.hip_x, pose.hip_z, leg)
            out += [*knee, *ankle]
        for ls in link_states(ROBOT, pose):
            out += list(ls.com())
        out += list(center_of_mass(ROBOT, pose))
        return out

    f = symbolic(kin)
    q = random_q(200)
    num = np.stack([np.broadcast_to(v, q.shape[1]) for v in kin(pose_of(list(q)))])
    sym = np.asarray(f.map(q.shape[1])(q))
    assert sym.shape == num.shape == (8 + 14 + 2, 200)
    np.testing.assert_allclose(sym, num, rtol=0, atol=1e-12)


def test_zmp_terms_numpy_and_casadi_agree():
    q = random_q(200)
    acc = RNG.normal(0.0, 3.0, (21, 200))  # (ẍ, z̈, φ̈) of the 7 links

    def terms(pose: Pose, a) -> list:
        links = link_states(ROBOT, pose)
        acc_t = [(a[i], a[7 + i], a[14 + i]) for i in range(7)]
        return list(zmp_terms(links, acc_t, G))

    qs, a_s = ca.SX.sym("q", 9), ca.SX.sym("a", 21)
    f = ca.Function("z", [qs, a_s], [ca.vertcat(*terms(pose_of([qs[i] for i in range(9)]), a_s))])
    num = np.stack(terms(pose_of(list(q)), acc))
    sym = np.asarray(f.map(200)(q, acc))
    np.testing.assert_allclose(sym, num, rtol=1e-14, atol=1e-12)


def random_y(n: int, rng: np.random.Generator) -> np.ndarray:
    """(9, n) refinement coordinates: hip, trunk, then ankle x, z and foot angle of both
    legs, the ankles within reach."""
    y = np.empty((9, n))
    y[0] = rng.uniform(-0.5, 1.5, n)
    y[1] = rng.uniform(0.5, 0.7, n)
    y[2] = rng.uniform(-0.3, 0.3, n)
    for k in (3, 6):
        r = rng.uniform(0.3, 0.55, n)
        a = rng.uniform(-0.6, 0.6, n)
        y[k] = y[0] + r * np.sin(a)
        y[k + 1] = y[1] - r * np.cos(a)
        y[k + 2] = rng.uniform(-0.5, 0.5, n)
    return y


def motion_of(y: np.ndarray, T: float) -> Motion:
    n = y.shape[1]
    sup = np.zeros(n, dtype=bool)
    feet = [FootTrack(y[k], y[k + 1], y[k + 2], sup) for k in (3, 6)]
    return Motion(np.arange(n) * T, y[0], y[1], y[2], feet[0], feet[1])


def test_geometry_function_is_the_planner_kinematics():
    """Outline points, joint angles and sole heights from the node geometry function
    (inverse kinematics on symbols) equal the numpy chain's (planner.motion.legs)."""
    rng = np.random.default_rng(7)
    y = random_y(100, rng)
    pose = legs(ROBOT, motion_of(y, 0.005))
    px, pz, joints, soles = (np.asarray(v) for v in geometry_function(ROBOT).map(100)(y))
    xs, zs = geometry_points(ROBOT, pose)
    np.testing.assert_allclose(px, np.stack(xs), rtol=0, atol=1e-12)
    np.testing.assert_allclose(pz, np.stack(zs), rtol=0, atol=1e-12)
    ref_joints, ref_soles = [], []
    for k, leg in ((3, pose.left), (6, pose.right)):
        j = joints_from_angles(pose.trunk, leg)
        ref_joints += [j.hip, j.knee, j.ankle]
        for px_ in (-ROBOT.foot.heel, ROBOT.foot.toe):
            ref_soles.append(frame_point(y[k], y[k + 1], y[k + 2], px_, -ROBOT.ankle_height)[1])
    np.testing.assert_allclose(joints, np.stack(ref_joints), rtol=0, atol=1e-12)
    np.testing.assert_allclose(soles, np.stack(ref_soles), rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_node_zmp_is_the_plans_multibody_zmp(seed):
    """At a node, the NLP's ZMP from the samples before, at and after it is the plan's
    multibody ZMP (planner.multibody.multibody: second differences) at that sample."""
    rng = np.random.default_rng(seed)
    T = 0.005
    n = 7
    y0 = random_y(1, rng)
    v, a = rng.normal(0, 0.3, (9, 1)), rng.normal(0, 3.0, (9, 1))
    t = (np.arange(n) - 3) * T
    y = y0 + v * t + 0.5 * a * t**2 + rng.normal(0, 1e-5, (9, n))
    mb = multibody(ROBOT, legs(ROBOT, motion_of(y, T)), T)
    zf = zmp_function(ROBOT, T)
    mg = ROBOT.total_mass * G
    for k in range(1, n - 1):
        num, den = (float(q) for q in zf(y[:, k - 1], y[:, k], y[:, k + 1]))
        assert den == pytest.approx(mb.fz[k] / mg, abs=1e-12)  # F_z / (m g)
        assert num / den == pytest.approx(mb.zmp[k], abs=1e-12)


def test_convex_parts_cover_the_outlines_exactly():
    """The separating lines are exact only for convex sets: the shank (l1..l7, with the
    reflex calf point) is cut into convex parts whose areas add up to the outline's."""

    def area(p):
        x, z = p[:, 0], p[:, 1]
        return 0.5 * (np.dot(x, np.roll(z, -1)) - np.dot(z, np.roll(x, -1)))

    ol = ROBOT.outlines
    for poly, n_parts in ((ol.shank, 2), (ol.foot, 1), (ol.thigh, 1)):
        pts = np.asarray(poly, dtype=float)
        parts = convex_parts(pts)
        assert len(parts) == n_parts
        assert set().union(*parts) == set(range(len(pts)))
        if len(pts) < 3:
            continue
        assert sum(area(pts[p]) for p in parts) == pytest.approx(area(pts), abs=1e-15)
        for p in parts:
            q = pts[p]
            d1, d2 = np.roll(q, -1, axis=0) - q, np.roll(q, -2, axis=0) - np.roll(q, -1, axis=0)
            turn = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
            assert np.all(turn * np.sign(area(q)) > 0)  # every vertex convex


def test_joint_samples_are_the_plans_closest_to_each_bound():
    """The movable joint rows sit where the plan comes closest to each joint bound (where
    a bound widened to the plan's own range is reached, at a single sample)."""
    from planner.refine.data import joint_samples

    n = 50
    wj = np.zeros((6, n))
    wj[0, 17] = -1.0  # joint 0 reaches its lower bound at sample 17
    wj[0, 30] = 0.4  # ... and comes closest to its upper bound at 30
    wj[4, 1] = 5.0  # the two outermost samples at each end do not count
    wj[4, 40] = 0.9
    limits = np.tile([-1.0, 1.0], 6)
    k = joint_samples(wj, limits)
    assert k.shape == (12,)
    assert k[0] == 17 and k[1] == 30 and k[9] == 40
    assert np.all((k >= 2) & (k <= n - 3))
