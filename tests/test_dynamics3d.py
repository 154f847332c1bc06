"""The 3-D legs' joint torques (planner.robot.dynamics3d, issue 27 groundwork) on the
paper's executable plan with its lateral sway, against pinocchio's RNEA on the same bodies
(tests/pin3d.py) with the same ground reaction; the roll joints' torques against HRP-2's
limits (hrp2_14 URDF <limit effort>: hip roll 175.4, ankle roll 73.1, hip yaw 86.2 N m)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from pin3d import configurations, pinocchio_legs

from planner.chain.lateral_loops import lateral_loops, legs_3d
from planner.chain.preview import gains_for
from planner.robot.dynamics3d import (
    JOINTS3D,
    ground_reaction,
    joint_torques_3d,
    leg3d,
    support_shares,
    trunk_body,
    zmp_3d,
)
from planner.robot.frontal import hrp2_frontal

LIMITS = {"hip_yaw": 86.2, "hip_roll": 175.4, "ankle_roll": 73.1}


@pytest.fixture(scope="module")
def motion3d(executable_plan):
    p = executable_plan
    frontal = hrp2_frontal()
    robot, m, T = p.problem.robot, p.final, p.problem.sample_time
    L = lateral_loops(robot, frontal, gains_for(p.problem), p.gait, m)
    solved = legs_3d(robot, frontal, m, L.pelvis)
    pelvis, qs = solved.pelvis, solved.joints
    legs = {s: leg3d(robot, m.trunk, solved.hips[s], qs[s]) for s in qs}
    trunk = trunk_body(robot, m.trunk, pelvis)
    zmp = zmp_3d([trunk, *(b for leg in legs.values() for b in leg.bodies)], T)
    ankles = {s: solved.ankles[s][:, :2] for s in ("left", "right")}
    shares = support_shares(zmp, ankles["left"], ankles["right"], m.left.support, m.right.support)
    tau = joint_torques_3d(trunk, legs, zmp, shares, T)
    return p, frontal, pelvis, qs, legs, trunk, zmp, shares, tau


def test_the_torques_are_pinocchios_rnea(motion3d) -> None:
    p, frontal, pelvis, qs, legs, trunk, zmp, shares, tau = motion3d
    robot, m, T = p.problem.robot, p.final, p.problem.sample_time
    model, _ = pinocchio_legs(robot, frontal)
    data = model.createData()
    n = m.t.size
    configs = configurations(pelvis, m.trunk, qs)
    every = [trunk, *(b for leg in legs.values() for b in leg.bodies)]
    forces, rates = [b.force(T) for b in every], [b.momentum_rate(T) for b in every]
    F, Mz = ground_reaction(every, forces, rates, zmp)  # the reaction both sides are given
    point = np.stack([zmp[:, 0], zmp[:, 1], np.zeros(n)], axis=1)
    feet = {s: model.getJointId(f"{s}_ankle_roll") for s in ("left", "right")}
    worst = 0.0
    for k in range(4, n - 4, 7):
        v = pin.difference(model, configs[k - 1], configs[k + 1]) / (2 * T)
        a = (
            pin.difference(model, configs[k], configs[k + 1])
            - pin.difference(model, configs[k - 1], configs[k])
        ) / T**2
        pin.forwardKinematics(model, data, configs[k])
        fext = [pin.Force.Zero() for _ in range(model.njoints)]
        for side, j in feet.items():
            f = shares[side][k] * F[k]
            moment = np.array([0.0, 0.0, shares[side][k] * Mz[k]])
            world = pin.Force(f, np.cross(point[k], f) + moment)  # about the world origin
            fext[j] = data.oMi[j].actInv(world)
        ref = pin.rnea(model, data, configs[k], v, a, fext)[6:]
        mine = np.array([tau[f"{s}_{name}"][k] for s in ("left", "right") for name in JOINTS3D])
        worst = max(worst, float(np.abs(mine - ref).max()))
    print(f"\n3-D leg torques against pinocchio's RNEA: largest difference {worst:.3f} N m")
    assert worst < 1.0


def test_the_roll_and_yaw_torques_against_hrp2s_limits(motion3d) -> None:
    *_, tau = motion3d
    peaks = {
        name: max(float(np.abs(tau[f"{s}_{name}"][4:-4]).max()) for s in ("left", "right"))
        for name in LIMITS
    }
    print("\npeak torques (N m):", {k: round(v, 1) for k, v in peaks.items()})
    for name, limit in LIMITS.items():
        assert peaks[name] < limit, (name, peaks[name], limit)
