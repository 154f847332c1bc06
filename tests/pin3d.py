"""A 3-D model of the 7-link robot in pinocchio (tests of the frontal plane: the lateral
multibody ZMP, the 3-D legs' torques): a free-floating pelvis carrying the trunk, and each
leg's hip yaw, roll and pitch, knee, ankle pitch and roll (the contract's chain), with the
planar model's masses and CoMs and the inertia tensors diag(I, I, ~0)."""

from __future__ import annotations

from typing import Any

import numpy as np


def pinocchio_legs(robot: Any, frontal: Any) -> tuple[Any, list[int]]:
    """A 3-D model of the 7 links in pinocchio: a free-floating pelvis carrying the trunk,
    each leg's yaw, roll and pitch at its hip joint, the knee, the ankle pitch and roll;
    rods' and boxes' inertias as the planar model's (I about the link's x and y)."""
    import pinocchio as pin

    m = pin.Model()
    root = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "pelvis")
    ln = robot.links

    def inertia(link):
        return pin.Inertia(
            link.mass,
            np.array([link.com[0], 0.0, link.com[1]]),
            np.diag([link.inertia, link.inertia, 1e-6]),
        )

    m.appendBodyToJoint(root, inertia(ln.trunk), pin.SE3.Identity())
    bodies = [root]
    for side, sign in (("left", 1.0), ("right", -1.0)):
        parent = root
        for name, joint, at, link in (
            ("hip_yaw", pin.JointModelRZ(), [0.0, sign * frontal.hip_width / 2, 0.0], None),
            ("hip_roll", pin.JointModelRX(), [0.0, 0.0, 0.0], None),
            ("hip_pitch", pin.JointModelRY(), [0.0, 0.0, 0.0], ln.thigh),
            ("knee", pin.JointModelRY(), [0.0, 0.0, -robot.thigh_length], ln.shank),
            ("ankle_pitch", pin.JointModelRY(), [0.0, 0.0, -robot.shank_length], None),
            ("ankle_roll", pin.JointModelRX(), [0.0, 0.0, 0.0], ln.foot),
        ):
            parent = m.addJoint(parent, joint, pin.SE3(np.eye(3), np.array(at)), f"{side}_{name}")
            if link is not None:
                m.appendBodyToJoint(parent, inertia(link), pin.SE3.Identity())
                bodies.append(parent)
    return m, bodies


def configurations(pelvis: np.ndarray, trunk: np.ndarray, joints: dict[str, Any]) -> list:
    """pinocchio's configuration of :func:`pinocchio_legs` at every sample: the pelvis
    (n, 3) pitched by the trunk pitch (the document's convention, about -y), then each
    leg's six joints (``joints[side]``: a LegJoints3D), left first."""
    import pinocchio as pin

    from planner.robot.dynamics3d import JOINTS3D

    out = []
    for k in range(pelvis.shape[0]):
        quat = pin.Quaternion(pin.utils.rotate("y", -trunk[k])).coeffs()
        q = [*pelvis[k], *quat]
        for side in ("left", "right"):
            q += [getattr(joints[side], name)[k] for name in JOINTS3D]
        out.append(np.array(q))
    return out
