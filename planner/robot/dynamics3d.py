"""Joint torques of the 3-D legs by inverse dynamics (issue 27 item 5 groundwork; the
planar model's is :mod:`planner.robot.dynamics`, whose rules this one extends).

The bodies: the trunk on the pelvis (no roll, no yaw), and per leg the thigh, shank and foot
of :mod:`planner.robot.legs3d`'s chain, each with the planar model's mass and CoM (in its
link frame: x forward, z up at zero angles) and the inertia tensor diag(I, I, 0) about its
CoM, I the planar model's (a STAND-IN for rods and boxes whose other moments the model
does not give). Accelerations are the planar model's second differences of the CoM
positions; each body's angular momentum R I Rᵀ ω (ω from its rotations a sample either
side) is differentiated the same way.

Ground reaction. The whole body's force F = Σ m_i (a_i + g ẑ) and, about the ZMP point
(p_x, p_y, 0), the vertical moment M_z that balances the bodies' (the ZMP has no horizontal
moment by definition): foot k carries w_k (F, M_z) applied there, w_left + w_right = 1
(:func:`support_shares`: 1 on a lone stance foot; in double support the ZMP's place on the
segment between the ankles in plan view, clipped to [0, 1]). With the soles side by side
that is the lateral split; on the straddle, whose ankles are 0.6 m apart in x and 0.19 m
in y, nearly the planar module's split by x. Tried first, the planar split (by x alone)
put the lateral moment of each share on its ankle roll: 54.7 N m at its peak on the
paper's plan (HRP-2's limit 73.1), 35.6 N m with this one; the pitch joints' peaks, in
single support, are the same under both.

Newton–Euler from each foot up: the force and the moment (about its proximal joint) that
the link above exerts on link i,

    F_i = m_i (a_i + g ẑ) + F_child − F_ext,
    τ_i = L̇_i + (c_i − O_i) × m_i (a_i + g ẑ) + τ_child + (D_i − O_i) × F_child
          − (E − O_i) × F_ext − M_ext,

and each joint's torque is τ_i on that joint's axis in the world (the hip's three joints
share the thigh's τ, the ankle's two the foot's): the torque its actuator applies to the
distal side, positive in the direction that increases the joint angle (right-handed about
the axis; the planar module's sign convention for the pitch joints).
Tested against pinocchio's RNEA on the same bodies (tests/test_dynamics3d.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.robot.legs3d import LegJoints3D, leg_fk, rot_x, rot_y, rot_z
from planner.robot.model import G, Link, RobotModel
from planner.robot.multibody import second_derivative

JOINTS3D = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")


@dataclass(frozen=True)
class Body:
    """One body's motion over the samples (world frame)."""

    mass: float  # kg
    com: np.ndarray  # (n, 3) m
    rotation: np.ndarray  # (n, 3, 3)
    inertia: np.ndarray  # (3, 3) kg m², about the CoM in the body frame

    def force(self, T: float) -> np.ndarray:
        """(n, 3) N: m (a + g ẑ), what the body's motion and weight ask of the others."""
        return self.mass * (second_derivative(self.com, T) + np.array([0.0, 0.0, G]))

    def momentum_rate(self, T: float) -> np.ndarray:
        """(n, 3) N m: d/dt of R I Rᵀ ω about the CoM."""
        R = self.rotation
        n = R.shape[0]
        omega = np.zeros((n, 3))
        rel = R[2:] @ np.swapaxes(R[:-2], 1, 2)  # R(k+1) R(k-1)ᵀ
        omega[1:-1] = _log(rel) / (2 * T)
        omega[0], omega[-1] = omega[1], omega[-2]
        ang = np.einsum("nij,jk,nlk,nl->ni", R, self.inertia, R, omega)
        return np.gradient(ang, T, axis=0)


def _log(R: np.ndarray) -> np.ndarray:
    """(n, 3) the rotation vectors of the rotations R (n, 3, 3) (angles below π)."""
    c = np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(c)
    w = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], 1)
    s = np.sin(angle)
    scale = np.where(s > 1e-12, angle / (2 * np.where(s > 1e-12, s, 1.0)), 0.5)
    return w * scale[:, None]


def body(link: Link, origin: np.ndarray, R: np.ndarray) -> Body:
    """A link's body: its CoM from its frame (origin, R)."""
    com = origin + np.einsum("nij,j->ni", R, [link.com[0], 0.0, link.com[1]])
    return Body(link.mass, com, R, np.diag([link.inertia, link.inertia, 0.0]))


@dataclass(frozen=True)
class Leg3D:
    """One leg's joints and bodies, and the joint axes in the world (n, 3) each."""

    hip: np.ndarray  # (n, 3) the hip joint
    knee: np.ndarray
    ankle: np.ndarray
    bodies: tuple[Body, Body, Body]  # thigh, shank, foot
    axes: dict[str, np.ndarray]


def leg3d(robot: RobotModel, trunk_pitch: np.ndarray, hip: np.ndarray, q: LegJoints3D) -> Leg3D:
    """The leg's frames by the chain of :mod:`planner.robot.legs3d`."""
    knee, ankle, R_foot = leg_fk(robot, trunk_pitch, hip, q)
    R_p = rot_y(-np.asarray(trunk_pitch, dtype=float))
    R_yaw = R_p @ rot_z(q.hip_yaw)
    R_roll = R_yaw @ rot_x(q.hip_roll)
    R_thigh = R_roll @ rot_y(q.hip_pitch)
    R_shank = R_thigh @ rot_y(q.knee)
    ln = robot.links
    axes = {
        "hip_yaw": R_p[:, :, 2],
        "hip_roll": R_yaw[:, :, 0],
        "hip_pitch": R_roll[:, :, 1],
        "knee": R_thigh[:, :, 1],
        "ankle_pitch": R_shank[:, :, 1],
        "ankle_roll": R_foot[:, :, 0],
    }
    bodies = (
        body(ln.thigh, hip, R_thigh),
        body(ln.shank, knee, R_shank),
        body(ln.foot, ankle, R_foot),
    )
    return Leg3D(hip, knee, ankle, bodies, axes)


def trunk_body(robot: RobotModel, trunk_pitch: np.ndarray, pelvis: np.ndarray) -> Body:
    return body(robot.links.trunk, pelvis, rot_y(-np.asarray(trunk_pitch, dtype=float)))


def support_shares(
    zmp: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    left_support: np.ndarray,
    right_support: np.ndarray,
) -> dict[str, np.ndarray]:
    """Each foot's share of the ground reaction (the module docstring): ``zmp``, ``left``
    and ``right`` (n, 2) the ZMP and the ankles in plan view (x, y)."""
    d = left - right
    u = np.einsum("ni,ni->n", zmp - right, d) / np.maximum(np.einsum("ni,ni->n", d, d), 1e-12)
    both = np.asarray(left_support, bool) & np.asarray(right_support, bool)
    w = np.where(both, np.clip(u, 0.0, 1.0), np.asarray(left_support, float))
    return {"left": w, "right": 1.0 - w}


def zmp_3d(bodies: list[Body], T: float) -> np.ndarray:
    """(n, 2) the ZMP (x, y) of the bodies' motion: the point of the floor about which the
    horizontal moment of their weights and inertia, Σ (c − p) × m (a + g ẑ) + L̇, is 0."""
    f = [b.force(T) for b in bodies]
    r = [b.momentum_rate(T) for b in bodies]
    fz = sum(fi[:, 2] for fi in f)
    px = sum(
        b.com[:, 0] * fi[:, 2] - b.com[:, 2] * fi[:, 0] - ri[:, 1]
        for b, fi, ri in zip(bodies, f, r, strict=True)
    )
    py = sum(
        b.com[:, 1] * fi[:, 2] - b.com[:, 2] * fi[:, 1] + ri[:, 0]
        for b, fi, ri in zip(bodies, f, r, strict=True)
    )
    return np.stack([px / fz, py / fz], axis=1)


def ground_reaction(
    bodies: list[Body], forces: list[np.ndarray], rates: list[np.ndarray], zmp: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The ground's force F (n, 3) on the bodies and its moment M_z (n,) about the vertical
    through the ZMP (n, 2): what balances their weights and inertia (the module docstring;
    ``forces`` and ``rates``: each body's :meth:`Body.force` and :meth:`Body.momentum_rate`)."""
    point = np.stack([zmp[:, 0], zmp[:, 1], np.zeros(zmp.shape[0])], axis=1)
    Mz = sum(
        np.cross(b.com - point, f)[:, 2] + r[:, 2]
        for b, f, r in zip(bodies, forces, rates, strict=True)
    )
    return np.asarray(sum(forces)), np.asarray(Mz)


def joint_torques_3d(
    trunk: Body,
    legs: dict[str, Leg3D],
    zmp: np.ndarray,
    shares: dict[str, np.ndarray],
    T: float,
) -> dict[str, np.ndarray]:
    """Every leg joint's torque (N m), ``{side}_{joint}`` for the six JOINTS3D per side
    (the module docstring): ``zmp`` (n, 2) the ZMP (x, y) on the floor, ``shares`` each
    foot's share of the ground reaction."""
    every = [trunk, *(b for leg in legs.values() for b in leg.bodies)]
    forces = [b.force(T) for b in every]
    rates = [b.momentum_rate(T) for b in every]
    point = np.stack([zmp[:, 0], zmp[:, 1], np.zeros(zmp.shape[0])], axis=1)
    F, Mz = ground_reaction(every, forces, rates, zmp)
    out: dict[str, np.ndarray] = {}
    k = 1
    for side, leg in legs.items():
        w = shares[side][:, None]
        f_ext, m_ext = w * F, w * np.stack([0 * Mz, 0 * Mz, Mz], axis=1)
        origins = (leg.hip, leg.knee, leg.ankle)
        f_child = np.zeros_like(F)
        tau_child = np.zeros_like(F)
        d_child = None
        taus = []
        for i in (2, 1, 0):  # foot, shank, thigh
            b, f_b, r_b, o = every[k + i], forces[k + i], rates[k + i], origins[i]
            f_i = f_b + f_child
            tau = r_b + np.cross(b.com - o, f_b)
            if d_child is None:  # the foot: the reaction share, no child
                f_i = f_i - f_ext
                tau = tau - np.cross(point - o, f_ext) - m_ext
            else:
                tau = tau + tau_child + np.cross(d_child - o, f_child)
            taus.append(tau)
            f_child, tau_child, d_child = f_i, tau, o
        tau_foot, tau_shank, tau_thigh = taus
        for name in JOINTS3D:
            t = tau_thigh if name.startswith("hip") else tau_shank if name == "knee" else tau_foot
            out[f"{side}_{name}"] = np.einsum("ni,ni->n", t, leg.axes[name])
        k += 3
    return out
