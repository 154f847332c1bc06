"""The frontal plane's two loops (planner.chain.lateral_loops, issue 27 groundwork) on the
paper's executable plan, HRP-2 with its feet 0.19 m apart: the lateral multibody ZMP of the
3-D legs follows the lateral reference to Kajita's 0.4 cm once the loops have run, stays
well inside the soles, and the roll joints stay inside HRP-2's ranges (hrp2_14 URDF,
LLEG_JOINT1 and JOINT5; the right leg mirrored)."""

from __future__ import annotations

import numpy as np
import pytest
from pin3d import configurations, pinocchio_legs

from planner.chain.lateral import lateral_support
from planner.chain.lateral_loops import lateral_loops
from planner.chain.preview import gains_for
from planner.robot.frontal import hrp2_frontal

# HRP-2's roll ranges as its hrp2_14 URDF publishes them (the left leg's; LLEG_JOINT1, 5)
HIP_ROLL_LEFT = np.radians([-20.0, 35.0])
ANKLE_ROLL_LEFT = np.radians([-35.0, 20.0])


@pytest.fixture(scope="module")
def loops(executable_plan):
    p = executable_plan
    frontal = hrp2_frontal()
    out = lateral_loops(p.problem.robot, frontal, gains_for(p.problem), p.gait, p.final)
    return p, frontal, out


def test_the_lateral_zmp_follows_its_reference_after_the_loops(loops) -> None:
    p, frontal, L = loops
    inner = slice(6, -6)  # the one-sided differences at the standing ends
    first = np.abs(L.zmp_first - L.zmp_ref)[inner].max()
    after = np.abs(L.zmp - L.zmp_ref)[inner].max()
    assert after < 0.004 < first  # Kajita 2003: 0.4 cm; loop 1 alone: 3.5 cm
    lo, hi = lateral_support(p.gait, frontal, p.t)
    margin = np.minimum(L.zmp - lo, hi - L.zmp)[inner]
    assert margin.min() > 0.04  # centimetres inside the soles sideways


def test_the_roll_joints_stay_in_hrp2s_ranges(loops) -> None:
    _, _, L = loops
    for side, sign in (("left", 1.0), ("right", -1.0)):
        for q, (lo, hi) in (
            (L.hip_roll[side], HIP_ROLL_LEFT),
            (L.ankle_roll[side], ANKLE_ROLL_LEFT),
        ):
            lo_s, hi_s = (lo, hi) if sign > 0 else (-hi, -lo)
            assert lo_s < q.min() and q.max() < hi_s, (side, np.degrees([q.min(), q.max()]))
    assert L.overreach == 0.0  # every 3-D leg reaches its ankle
    assert np.abs(L.pelvis).max() < 0.11  # the sway: about 10 cm, over the stance foot


def test_the_lateral_multibody_zmp_is_pinocchios(loops) -> None:
    """The lateral multibody ZMP of the 3-D legs against one computed from pinocchio's
    model of the same robot: each body's CoM and rotation from pinocchio's forward
    kinematics, its angular momentum R I Rᵀ ω (ω from the rotations), the moment balance
    about x at the ground. What differs is the loops' roll term (I ψ̈ with ψ the leg
    plane's tilt, where pinocchio has the whole rotation): 1.2 mm at most here."""
    import pinocchio as pin

    from planner.chain.lateral_loops import legs_3d
    from planner.robot.model import G
    from planner.robot.multibody import second_derivative

    p, frontal, L = loops
    robot, m, T = p.problem.robot, p.final, p.problem.sample_time
    model, bodies = pinocchio_legs(robot, frontal)
    data = model.createData()
    n = m.t.size
    solved = legs_3d(robot, frontal, m, L.pelvis)
    pelvis, qs = solved.pelvis, solved.joints
    com = np.zeros((len(bodies), n, 3))
    rot = np.zeros((len(bodies), n, 3, 3))
    for k, q in enumerate(configurations(pelvis, m.trunk, qs)):
        pin.forwardKinematics(model, data, q)
        for b, joint in enumerate(bodies):
            oMi = data.oMi[joint]
            com[b, k] = oMi.act(model.inertias[joint].lever)
            rot[b, k] = oMi.rotation
    num = np.zeros(n)
    den = np.zeros(n)
    for b, joint in enumerate(bodies):
        mass = model.inertias[joint].mass
        acc = second_derivative(com[b], T)
        fz = mass * (acc[:, 2] + G)
        num += fz * com[b][:, 1] - mass * acc[:, 1] * com[b][:, 2]
        # angular momentum about the CoM, world frame: R I Rᵀ ω, ω from R(k+1) R(k-1)ᵀ
        inertia = model.inertias[joint].inertia
        omega = np.zeros((n, 3))
        for k in range(1, n - 1):
            omega[k] = pin.log3(rot[b, k + 1] @ rot[b, k - 1].T) / (2 * T)
        ang = np.einsum("nij,jk,nlk,nl->ni", rot[b], inertia, rot[b], omega)
        num += np.gradient(ang[:, 0], T)
        den += fz
    zmp_pin = num / den
    inner = slice(8, -8)
    diff = np.abs(zmp_pin - L.zmp)[inner]
    print(f"\nlateral ZMP, loops vs pinocchio: largest difference {1000 * diff.max():.2f} mm")
    assert diff.max() < 0.0025
