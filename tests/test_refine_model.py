"""The refinement's model code on CasADi symbols agrees with the numpy evaluation.

planner.refine builds its NLP from the same functions the analytic planner evaluates on
numpy arrays (planner.kinematics, planner.multibody.zmp_terms), called on CasADi SX
symbols. Here both evaluations are compared on random states, to 1e-12:
- leg forward kinematics (knee, ankle), every link's CoM, the whole-body CoM;
- the multibody ZMP terms (numerator, denominator) for given link accelerations;
- the refinement's node function, whose link accelerations come from automatic
  differentiation along a trajectory: against zmp_terms with the accelerations of the
  same polynomial trajectory obtained independently (exact second derivatives by
  nested forward-mode AD are checked against a 4th-order central difference, 1e-7).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from planner.kinematics import LegAngles, Pose, center_of_mass, leg_fk, link_states
from planner.multibody import zmp_terms
from planner.refine.constraints import node_function, pose_of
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


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_node_zmp_is_zmp_terms_with_exact_accelerations(seed):
    """The node function's ZMP for q(t) = q0 + q1 t + q2 t²/2 + q3 t³/6 at t = 0 equals
    zmp_terms with the link accelerations of that trajectory."""
    rng = np.random.default_rng(seed)
    q0 = random_q(1)[:, 0]
    q1, q2, q3 = rng.normal(0, 0.5, 9), rng.normal(0, 3.0, 9), rng.normal(0, 10.0, 9)
    node = node_function(ROBOT)
    num, den = (float(v) for v in node(q0, q1, q2)[:2])
    mg = ROBOT.total_mass * G

    def link_values(t: float) -> np.ndarray:
        q = q0 + q1 * t + q2 * t**2 / 2 + q3 * t**3 / 6
        links = link_states(ROBOT, pose_of(list(q)))
        coms = [ls.com() for ls in links]
        return np.array([c[0] for c in coms] + [c[1] for c in coms] + [ls.phi for ls in links])

    # Exact second derivatives at t = 0 by differentiating twice in time (not the node's
    # jtimes chain rule), which a 4th-order central difference of the numpy kinematics
    # confirms.
    t = ca.SX.sym("t")
    qt = q0 + q1 * t + q2 * t**2 / 2 + q3 * t**3 / 6
    links_t = link_states(ROBOT, pose_of([qt[i] for i in range(9)]))
    coms_t = [ls.com() for ls in links_t]
    ft = ca.vertcat(*[c[0] for c in coms_t], *[c[1] for c in coms_t], *[ls.phi for ls in links_t])
    second = ca.Function("acc", [t], [ca.jacobian(ca.jacobian(ft, t), t)])
    a = np.asarray(second(0.0)).reshape(-1)
    h = 1e-3
    f2, f1, f0, fm1, fm2 = (link_values(k * h) for k in (2, 1, 0, -1, -2))
    fd = (-f2 + 16 * f1 - 30 * f0 + 16 * fm1 - fm2) / (12 * h * h)
    np.testing.assert_allclose(a, fd, rtol=0, atol=1e-6)
    links = link_states(ROBOT, pose_of(list(q0)))
    ref_num, ref_den = zmp_terms(links, [(a[i], a[7 + i], a[14 + i]) for i in range(7)], G)
    assert num == pytest.approx(float(ref_num) / mg, abs=1e-12)
    assert den == pytest.approx(float(ref_den) / mg, abs=1e-12)


def test_leg_angles_are_the_pose():
    """pose_of keeps the link angles as given (leg 0 as left, leg 1 as right)."""
    q = random_q(1)[:, 0]
    pose = pose_of(list(q))
    assert pose.left == LegAngles(q[3], q[4], q[5])
    assert pose.right == LegAngles(q[6], q[7], q[8])
