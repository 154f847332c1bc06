"""The 3-D leg (planner.robot.legs3d, issue 27 item 4 groundwork): the exact inverse
kinematics of the yaw-roll-pitch hip, pitch knee and pitch-roll ankle on a pitched pelvis,
checked by its own forward kinematics and by pinocchio's on the same chain; the contract's
tilted leg plane; the small hip yaw a pitched trunk needs."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from planner.robot.legs3d import LegJoints3D, leg_fk, leg_ik, rot_y, tilted_knee
from planner.robot.model import hrp2

ROBOT = hrp2()


def _targets(n: int, seed: int, pitched_soles: bool = True):
    rng = np.random.default_rng(seed)
    trunk = rng.uniform(-0.15, 0.15, n)
    hip = np.stack([np.zeros(n), np.full(n, 0.06), np.full(n, 0.62)], axis=1)
    ankle = np.stack(
        [rng.uniform(-0.2, 0.2, n), 0.06 + rng.uniform(-0.04, 0.09, n), rng.uniform(0.11, 0.25, n)],
        axis=1,
    )
    foot = rng.uniform(-0.3, 0.3, n) if pitched_soles else np.zeros(n)
    return trunk, hip, ankle, foot


def test_forward_kinematics_gives_back_the_ankle_and_the_flat_sole() -> None:
    trunk, hip, ankle, foot = _targets(200, 1)
    q = leg_ik(ROBOT, trunk, hip, ankle, foot)
    _, a, R = leg_fk(ROBOT, trunk, hip, q)
    np.testing.assert_allclose(a, ankle, atol=1e-9)
    np.testing.assert_allclose(R, rot_y(-foot), atol=1e-9)  # pitched, no roll, no yaw
    assert (q.knee > 0).all()  # bent forward


def _pinocchio_chain(trunk: float, hip: np.ndarray) -> tuple[pin.Model, list[int]]:
    """The same chain in pinocchio: yaw, roll, pitch at the hip joint on the pitched
    pelvis, the knee a thigh below, the ankle pitch a shank below, then the ankle roll."""
    m = pin.Model()
    place = pin.SE3(pin.utils.rotate("y", -trunk), hip)
    ids = []
    parent = 0
    for name, joint, at in (
        ("hip_yaw", pin.JointModelRZ(), place),
        ("hip_roll", pin.JointModelRX(), pin.SE3.Identity()),
        ("hip_pitch", pin.JointModelRY(), pin.SE3.Identity()),
        ("knee", pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0, 0, -ROBOT.thigh_length]))),
        (
            "ankle_pitch",
            pin.JointModelRY(),
            pin.SE3(np.eye(3), np.array([0, 0, -ROBOT.shank_length])),
        ),
        ("ankle_roll", pin.JointModelRX(), pin.SE3.Identity()),
    ):
        parent = m.addJoint(parent, joint, at, name)
        ids.append(parent)
    return m, ids


def test_pinocchio_on_the_same_chain_reaches_the_same_knee_ankle_and_sole() -> None:
    trunk, hip, ankle, foot = _targets(20, 2)
    q = leg_ik(ROBOT, trunk, hip, ankle, foot)
    knee, _, _ = leg_fk(ROBOT, trunk, hip, q)
    for k in range(trunk.size):
        model, ids = _pinocchio_chain(float(trunk[k]), hip[k])
        data = model.createData()
        angles = [getattr(q, f)[k] for f in LegJoints3D.__dataclass_fields__]
        pin.forwardKinematics(model, data, np.array(angles))
        np.testing.assert_allclose(data.oMi[ids[3]].translation, knee[k], atol=1e-9)
        np.testing.assert_allclose(data.oMi[ids[4]].translation, ankle[k], atol=1e-9)
        np.testing.assert_allclose(data.oMi[ids[5]].rotation, rot_y(-foot[k])[0], atol=1e-9)


def test_a_flat_sole_keeps_the_knee_in_the_contracts_tilted_plane() -> None:
    # Soles flat (a standing leg): the leg's plane contains x, the knee is the tilted
    # sagittal leg's. A pitched sole on a tilted leg turns that plane about z a little:
    # the contract's geometry and the exact joints then differ (issue 27: to settle).
    trunk, hip, ankle, flat = _targets(100, 3, pitched_soles=False)
    knee, _, _ = leg_fk(ROBOT, trunk, hip, leg_ik(ROBOT, trunk, hip, ankle, flat))
    np.testing.assert_allclose(knee, tilted_knee(ROBOT, hip, ankle, flat), atol=1e-9)
    _, _, _, pitched = _targets(100, 3)
    knee_p, _, _ = leg_fk(ROBOT, trunk, hip, leg_ik(ROBOT, trunk, hip, ankle, pitched))
    off = np.linalg.norm(knee_p - tilted_knee(ROBOT, hip, ankle, pitched), axis=1)
    assert 1e-4 < off.max() < 0.05, off.max()


def test_a_pitched_trunk_needs_a_little_hip_yaw() -> None:
    # The figure: about 2 deg of hip yaw at 8 deg of trunk pitch, with the leg
    # swayed; the hip roll then differs from the leg plane's tilt by about 0.1 deg.
    trunk = np.array([np.radians(8.0)])
    hip = np.array([[0.0, 0.06, 0.62]])
    ankle = np.array([[0.0, 0.06 + 0.09, 0.105]])  # the foot 9 cm out: a swayed stance
    q = leg_ik(ROBOT, trunk, hip, ankle, np.zeros(1))
    tilt = np.degrees(np.arctan2(0.09, 0.62 - 0.105))
    yaw, roll = np.degrees(q.hip_yaw[0]), np.degrees(q.hip_roll[0])
    print(f"\nhip yaw {yaw:.2f} deg, roll {roll:.2f} deg, tilt {tilt:.2f} deg")
    assert 0.5 < abs(yaw) < 3.0
    assert abs(abs(roll) - tilt) < 0.5
    assert q.hip_roll[0] > 0  # the foot toward +y: positive roll (contract)
