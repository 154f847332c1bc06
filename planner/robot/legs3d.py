"""A leg in 3-D: the contract's tilted leg plane, and the robot's own six joints by exact
inverse kinematics (issue 27 item 4; not yet used by the plan document).

Frames (contract, "The frontal plane"): x forward, y to the robot's left, z up; rotations
right-handed about the named axis. The pelvis frame is the trunk's: at the pelvis centre,
turned about +y by θ_p = −trunk pitch (the document's pitches are counter-clockwise in the
x–z drawing, a rotation about −y). Each leg is the chain

    pelvis → hip yaw (z) → hip roll (x) → hip pitch (y) → knee (y) → ankle pitch (y)
           → ankle roll (x) → sole,

each axis that of the frame turned by the joints before it (HRP-2's and Talos' order), the
hip joint at ±``hip_width``/2 on the pelvis's y axis, the thigh ``thigh_length`` and the
shank ``shank_length`` down their frames' −z, the axes of the hip and of the ankle meeting
(a leg with a lateral offset in its shank is reduced to this form by its model).

The contract's geometry: a leg's plane (hip joint, knee, ankle) is the sagittal leg tilted
about the world x axis through the hip joint. Given the hip joint, the ankle (a true 3-D
point) and the sole's pitch, :func:`tilted_knee` places the knee in that plane (the knee
forward), and :func:`leg_ik` gives the six joints that reach it with the sole flat
sideways and pointing along x, in closed form: from the ankle, the hip as seen in the sole
frame gives the knee (law of cosines), the ankle roll and pitch; the hip's rotation is then
what is left, split as yaw-roll-pitch (Kajita et al., *Introduction to Humanoid Robotics*,
§2.5, for this joint order). :func:`leg_fk` is the chain itself; FK(IK) is tested to 1e-9 m
and both against pinocchio on the same chain (tests/test_legs3d.py).

Vectorised: every argument may be an array over samples (shape (n,) or (n, 3)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.robot.kinematics import LegAngles
from planner.robot.kinematics import leg_ik as planar_leg_ik
from planner.robot.model import RobotModel


def rot_x(a: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations about +x by the angles a (rad)."""
    a = np.atleast_1d(np.asarray(a, dtype=float))
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2
    )


def rot_y(a: np.ndarray) -> np.ndarray:
    a = np.atleast_1d(np.asarray(a, dtype=float))
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2
    )


def rot_z(a: np.ndarray) -> np.ndarray:
    a = np.atleast_1d(np.asarray(a, dtype=float))
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2
    )


def _apply(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.einsum("nij,nj->ni", R, np.broadcast_to(v, (R.shape[0], 3)))


@dataclass(frozen=True)
class LegJoints3D:
    """The six joints of one leg (rad), each an array over samples."""

    hip_yaw: np.ndarray
    hip_roll: np.ndarray
    hip_pitch: np.ndarray
    knee: np.ndarray
    ankle_pitch: np.ndarray
    ankle_roll: np.ndarray


def tilted_knee(
    robot: RobotModel, hip_joint: np.ndarray, ankle: np.ndarray, foot_pitch: np.ndarray
) -> np.ndarray:
    """(n, 3) the knee in the leg's plane (the contract's geometry): the planar leg of
    :func:`planner.robot.kinematics.leg_ik` solved in the plane through the hip joint and
    the ankle parallel to x, whose in-plane drop is the hip-ankle distance in y–z (longer
    than the height drop when the leg is tilted: the knee bends less), then tilted."""
    d = np.asarray(ankle, dtype=float) - np.asarray(hip_joint, dtype=float)
    drop = np.hypot(d[:, 1], d[:, 2])
    tilt = np.arctan2(d[:, 1], -d[:, 2])  # about +x: the ankle toward +y for tilt > 0
    legs: LegAngles = planar_leg_ik(robot, 0.0, 0.0, d[:, 0], -drop, foot_pitch)
    lu = robot.thigh_length
    kx, kz = lu * np.sin(legs.thigh), -lu * np.cos(legs.thigh)  # in the plane, hip at 0
    return np.asarray(hip_joint, dtype=float) + np.stack(
        [kx, -np.sin(tilt) * kz, np.cos(tilt) * kz], axis=1
    )


def leg_ik(
    robot: RobotModel,
    trunk_pitch: np.ndarray,
    hip_joint: np.ndarray,
    ankle: np.ndarray,
    foot_pitch: np.ndarray,
) -> LegJoints3D:
    """The six joints that put the ankle at ``ankle`` (n, 3) with the sole pitched by
    ``foot_pitch`` (the document's convention), flat sideways and along x, from the hip
    joint at ``hip_joint`` (n, 3) on a pelvis pitched by ``trunk_pitch`` (the module
    docstring). The knee bends forward (positive)."""
    lu, ll = robot.thigh_length, robot.shank_length
    R_sole = rot_y(-np.asarray(foot_pitch, dtype=float))
    r = np.einsum("nji,nj->ni", R_sole, np.asarray(hip_joint) - np.asarray(ankle))
    c2 = np.einsum("ni,ni->n", r, r)
    knee = np.arccos(np.clip((c2 - lu * lu - ll * ll) / (2 * lu * ll), -1.0, 1.0))
    ankle_roll = np.arctan2(r[:, 1], r[:, 2])
    # v: the hip from the ankle in the shank's frame; the ankle pitch turns it onto r
    vx, vz = -lu * np.sin(knee), lu * np.cos(knee) + ll
    wz = np.hypot(r[:, 1], r[:, 2])
    ankle_pitch = np.arctan2(vx, vz) - np.arctan2(r[:, 0], wz)
    R_thigh = R_sole @ rot_x(-ankle_roll) @ rot_y(-ankle_pitch - knee)
    M = np.swapaxes(rot_y(-np.asarray(trunk_pitch, dtype=float)), 1, 2) @ R_thigh
    # a folded leg can lift its ankle above the hip: keep the angles continuous in time
    # (atan2 wraps at ±π, and the finite differences of the speeds and the ZMP would see
    # a 2π step), as planner.chain.motion.legs does in the sagittal plane
    return LegJoints3D(
        hip_yaw=np.unwrap(np.arctan2(-M[:, 0, 1], M[:, 1, 1])),
        hip_roll=np.arcsin(np.clip(M[:, 2, 1], -1.0, 1.0)),
        hip_pitch=np.unwrap(np.arctan2(-M[:, 2, 0], M[:, 2, 2])),
        knee=knee,
        ankle_pitch=np.unwrap(ankle_pitch),
        ankle_roll=np.unwrap(ankle_roll),
    )


def leg_fk(
    robot: RobotModel, trunk_pitch: np.ndarray, hip_joint: np.ndarray, q: LegJoints3D
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The chain itself: knee (n, 3), ankle (n, 3) and the sole's rotation (n, 3, 3)."""
    R = rot_y(-np.asarray(trunk_pitch, dtype=float)) @ rot_z(q.hip_yaw) @ rot_x(q.hip_roll)
    R = R @ rot_y(q.hip_pitch)
    knee = np.asarray(hip_joint, dtype=float) + _apply(R, np.array([0.0, 0.0, -robot.thigh_length]))
    R = R @ rot_y(q.knee)
    ankle = knee + _apply(R, np.array([0.0, 0.0, -robot.shank_length]))
    return knee, ankle, R @ rot_y(q.ankle_pitch) @ rot_x(q.ankle_roll)
