"""Joint torques of the 7-link model by inverse dynamics (the paper's §III model).

Not a block of the paper (which plans kinematics and the ZMP only): issue "Executable
plans", item 2, so that a plan can be checked against the robot's torque limits.

What it computes: at every sample, the hip, knee and ankle torques of both legs that make
the 7 links follow the planned motion while the ground pushes back where the plan says, at
the multibody ZMP of :mod:`planner.robot.multibody`.

Ground reaction. The total ground reaction force on the robot is Newton's
    F = Σ m_i (a_i + g ẑ)          (x and z components, a_i the link CoM accelerations),
and it acts at the ZMP (p, 0) on the floor with no moment of its own about y: that is what
the multibody ZMP means, so the reaction used here balances the whole body exactly.
Split rule: foot k carries the share w_k F, applied at the same point (p, 0), with
w_left + w_right = 1 whenever a foot bears weight and w = 0 for a swinging foot. In single
support the stance foot carries everything; in double support (:func:`support_weights`)
the share follows the ZMP's place between the ankles,
    w_rear = (x_front − p) / (x_front − x_rear),   w_front = 1 − w_rear,
clipped to [0, 1] (a ZMP under a toe puts the whole weight on that foot), 0.5/0.5 with
the ankles side by side. The double-support split of a real robot is statically
indeterminate (it depends on its force control); this rule moves the load smoothly from
the rear foot to the front foot as the ZMP travels between them, which is how the ZMP
reference shifts the weight. :func:`support_weight_terms` gives the same shares before
clipping as a + b p, affine in the ZMP, for an optimiser's symbolic rows.

What the rule cannot see (measured on the paper's case, 0.20 x 0.05 m obstacle): with the
ankles side by side the sagittal ZMP says nothing about the split (in 3-D the lateral ZMP
decides it), so 0.5/0.5 holds until lift-off and the stance share then jumps to 1 in one
sample: the knee torque jumps by up to 68 N m there. At a touchdown the ZMP sits at the
rear sole's centre, 1.5 cm ahead of its ankle, so the new foot takes about 8 % at once; and
the ZMP can leave a 40 ms double support before reaching the front ankle (up to 40 % jump
at that lift-off). These jumps are in the split only: the total reaction, and so the
torques of single support, where the peaks are, are not affected. A split by the ZMP's
distance to each sole was tried and was no smoother (a 52 % jump, ankle peaks 13 N m
higher), so the rule the issue names was kept.

Newton–Euler, from each foot up to the hip. For link i with proximal joint O_i, CoM c_i,
child joint D_i, the force F_c and the counter-clockwise moment τ_c it exerts on its
child, and the external force F_e at E (only the foot has one: the reaction share):
    F_i = m_i (a_i + g ẑ) + F_c − F_e
    τ_i = I_i φ̈_i + (c_i − O_i) × m_i (a_i + g ẑ) + τ_c + (D_i − O_i) × F_c − (E − O_i) × F_e
with the planar cross product r × F = r_x F_z − r_z F_x. τ_i is the moment the proximal
joint exerts on link i, counter-clockwise positive in the x-z drawing (contract angles).

Sign convention of the result: the robot's joint convention (pitch about +y, y to the
robot's left; hip = φ_trunk − φ_thigh, knee = φ_thigh − φ_shank, ankle = φ_shank − φ_foot).
The torque is the one the joint's actuator applies to the distal link, positive in the
direction that increases the joint angle. Increasing a joint angle turns the distal link
clockwise in the x-z drawing (its φ decreases), so joint torque = −τ_i. Examples: a
hanging swing leg held with its foot forward of the hip needs a negative hip torque;
a ZMP in front of the stance ankle needs a positive ankle torque. This is also the
generalized force of a revolute-y joint in pinocchio or a URDF (tested against pinocchio's
RNEA in tests/test_dynamics.py).

:func:`leg_joint_torques` is written once for floats, numpy arrays (vectorised over
samples) and CasADi symbols; :func:`joint_torques` evaluates it on a sampled motion with
the accelerations and the ZMP of :func:`planner.robot.multibody.multibody`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from planner.robot.kinematics import LinkState, Num, Pose, backend_for, link_states
from planner.robot.model import G, RobotModel
from planner.robot.multibody import second_derivative, zmp_terms

LINKS = (
    "trunk",
    "left_thigh",
    "left_shank",
    "left_foot",
    "right_thigh",
    "right_shank",
    "right_foot",
)
JOINTS = ("left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle")
SIDE_BY_SIDE = 1e-9  # m: ankles closer than this along x share the load half and half


def _cross(rx: Num, rz: Num, fx: Num, fz: Num) -> Num:
    # planar r × F, counter-clockwise positive in the x-z drawing
    return rx * fz - rz * fx


def leg_joint_torques(
    robot: RobotModel,
    links: Sequence[LinkState],
    acc: Sequence[tuple[Num, Num, Num]],
    zmp_x: Num,
    support_weights: tuple[Num, Num],
    g: float = G,
) -> dict[str, Num]:
    """Hip, knee and ankle torques (N m, robot convention; see the module docstring) of
    both legs.

    ``links``: the 7 :class:`LinkState` of :func:`planner.robot.kinematics.link_states`;
    ``acc[i]`` = (ẍ_i, z̈_i, φ̈_i) of link i's CoM and angle (m/s², rad/s²);
    ``zmp_x``: the ZMP x (m); ``support_weights``: (w_left, w_right), each foot's share of
    the ground reaction. Floats, numpy arrays (broadcast together) or CasADi symbols.
    ``robot``: the model the links came from (ValueError if their inertial data differ)."""
    names = tuple(ls.name for ls in links)
    if names != LINKS or len(acc) != len(LINKS):
        raise ValueError(f"need the 7 links {LINKS} and 7 accelerations, got {names}, {len(acc)}")
    for ls in links:
        if ls.link != getattr(robot.links, ls.name.rsplit("_", 1)[-1]):
            raise ValueError(f"link {ls.name} is not {robot.name}'s")
    if len(support_weights) != 2:
        raise ValueError("support_weights is (w_left, w_right)")
    _check_shapes(links, acc, zmp_x, support_weights)
    # the whole-body ground reaction: what every link's inertia and weight need
    fx: Num = 0.0
    fz: Num = 0.0
    for ls, (ax, az, _) in zip(links, acc, strict=True):
        fx = fx + ls.link.mass * ax
        fz = fz + ls.link.mass * (az + g)
    out: dict[str, Num] = {}
    for k, side in enumerate(("left", "right")):
        w = support_weights[k]
        # foot first: its external force is the reaction share at (zmp_x, 0)
        chain = [(i, ls) for i, ls in enumerate(links) if ls.name.startswith(side)][::-1]
        f_cx: Num = 0.0  # force on the child link (the one below), N
        f_cz: Num = 0.0
        tau_c: Num = 0.0  # moment on the child link, N m, ccw
        d_x: Num = 0.0  # the child's joint (the one below), m
        d_z: Num = 0.0
        torques = []
        for j, (i, ls) in enumerate(chain):
            ax, az, aphi = acc[i]
            m = ls.link.mass
            ox, oz = ls.origin_x, ls.origin_z
            cx, cz = ls.com()
            mx, mz = m * ax, m * (az + g)
            f_ix = mx + f_cx
            f_iz = mz + f_cz
            tau = ls.link.inertia * aphi + _cross(cx - ox, cz - oz, mx, mz)
            if j == 0:  # the foot: ground reaction share, no child
                ex, ez = w * fx, w * fz
                f_ix = f_ix - ex
                f_iz = f_iz - ez
                tau = tau - _cross(zmp_x - ox, -oz, ex, ez)
            else:
                tau = tau + tau_c + _cross(d_x - ox, d_z - oz, f_cx, f_cz)
            torques.append(-tau)  # robot convention: + increases the joint angle
            f_cx, f_cz, tau_c, d_x, d_z = f_ix, f_iz, tau, ox, oz
        out[f"{side}_ankle"], out[f"{side}_knee"], out[f"{side}_hip"] = torques
    return {name: out[name] for name in JOINTS}


def _check_shapes(
    links: Sequence[LinkState],
    acc: Sequence[tuple[Num, Num, Num]],
    zmp_x: Num,
    weights: tuple[Num, Num],
) -> None:
    values: list[Num] = [zmp_x, *weights]
    for ls, a in zip(links, acc, strict=True):
        if len(a) != 3:
            raise ValueError(f"acceleration of {ls.name} must be (x_ddot, z_ddot, phi_ddot)")
        values += [ls.origin_x, ls.origin_z, ls.phi, *a]
    if backend_for(*values).symbolic:
        return  # symbols: the optimiser's own shapes
    try:
        np.broadcast_shapes(*(np.shape(v) for v in values))
    except ValueError:
        shapes = sorted({np.shape(v) for v in values})
        raise ValueError(f"inputs of mismatched shapes {shapes}") from None


def support_weight_terms(
    left_x: np.ndarray,
    right_x: np.ndarray,
    left_support: np.ndarray,
    right_support: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(a_left, b_left, a_right, b_right): each foot's share a + b p of the ground reaction
    before clipping, p the ZMP x; affine in p, so usable on a symbolic ZMP (an optimiser's
    row) with the feet known.

    Single support: the stance foot 1, the other 0. Double support, ankles apart: the
    left share (x_right − p)/(x_right − x_left), which is the rear foot's
    (x_front − p)/(x_front − x_rear) whichever foot is in front; ankles side by side (closer
    than SIDE_BY_SIDE along x): 0.5 each. Raises ValueError on mismatched shapes and when
    neither foot bears weight (this model has no flight phase)."""
    arrays = [np.asarray(v) for v in (left_x, right_x, left_support, right_support)]
    if len({a.shape for a in arrays}) != 1:
        raise ValueError(f"inputs of mismatched shapes {[a.shape for a in arrays]}")
    xl, xr = (np.asarray(a, dtype=float) for a in arrays[:2])
    sl, sr = (np.asarray(a, dtype=bool) for a in arrays[2:])
    if np.any(~(sl | sr)):
        k = int(np.flatnonzero(np.atleast_1d(~(sl | sr)))[0])
        raise ValueError(f"no foot bears weight at sample {k}")
    ds = sl & sr
    d = xr - xl
    apart = ds & (np.abs(d) >= SIDE_BY_SIDE)
    inv = 1.0 / np.where(apart, d, 1.0)
    a_left = np.where(apart, xr * inv, np.where(ds, 0.5, sl.astype(float)))
    b_left = np.where(apart, -inv, 0.0)
    a_right = np.where(apart, -xl * inv, np.where(ds, 0.5, sr.astype(float)))
    return a_left, b_left, a_right, -b_left


def support_weights(
    zmp_x: np.ndarray,
    left_x: np.ndarray,
    right_x: np.ndarray,
    left_support: np.ndarray,
    right_support: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(w_left, w_right): each foot's share of the ground reaction (the module's rule).

    Single support: (1, 0) or (0, 1). Double support: the rear foot carries
    (x_front − p)/(x_front − x_rear) clipped to [0, 1], the front foot the rest; ankles
    side by side: 0.5 each (:func:`support_weight_terms`, whose errors it raises; the ZMP
    must have the feet's shape too)."""
    if np.shape(zmp_x) != np.shape(left_x):
        raise ValueError(f"inputs of mismatched shapes {np.shape(zmp_x)}, {np.shape(left_x)}")
    p = np.asarray(zmp_x, dtype=float)
    a_l, b_l, a_r, b_r = support_weight_terms(left_x, right_x, left_support, right_support)
    # clipping both keeps the sum 1: in double support the two raw shares add up to 1
    return np.clip(a_l + b_l * p, 0.0, 1.0), np.clip(a_r + b_r * p, 0.0, 1.0)


def link_accelerations(
    links: Sequence[LinkState], T: float
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(ẍ, z̈, φ̈) of every link's CoM and angle, sampled at T, by
    :func:`planner.robot.multibody.second_derivative` (the multibody ZMP's own scheme)."""
    coms = [ls.com() for ls in links]
    n = np.shape(coms[0][0])
    stacked = np.stack(
        [np.asarray(c[0], float) for c in coms]
        + [np.asarray(c[1], float) for c in coms]
        + [np.broadcast_to(np.asarray(ls.phi, float), n) for ls in links],
        axis=1,
    )
    acc = second_derivative(stacked, T)
    k = len(links)
    return [(acc[:, i], acc[:, k + i], acc[:, 2 * k + i]) for i in range(k)]


def joint_torques(
    robot: RobotModel,
    pose: Pose,
    left_x: np.ndarray,
    right_x: np.ndarray,
    left_support: np.ndarray,
    right_support: np.ndarray,
    T: float,
    g: float = G,
) -> dict[str, np.ndarray]:
    """Joint torques (N m, robot convention) of a sampled motion at sample time T (s).

    ``pose``: arrays of one value per sample (e.g. ``planner.chain.motion.legs(robot, motion)``);
    ``left_x``, ``right_x``: ankle x (m); ``left_support``, ``right_support``: bearing
    weight (bool), the foot tracks' ``.x`` and ``.support``. Accelerations and the ZMP are
    the multibody ones (:mod:`planner.robot.multibody`), the split by :func:`support_weights`."""
    n = np.shape(pose.hip_x)
    inputs = [pose.hip_x, pose.hip_z, pose.trunk]
    for leg in (pose.left, pose.right):
        inputs += [leg.thigh, leg.shank, leg.foot]
    inputs += [left_x, right_x, left_support, right_support]
    if len(n) != 1 or any(np.shape(f) != n for f in inputs):
        raise ValueError(
            f"every input needs one value per sample, got shapes {[np.shape(f) for f in inputs]}"
        )
    links = link_states(robot, pose)
    acc = link_accelerations(links, T)
    num, den = zmp_terms(links, acc, g)
    zmp = num / den
    w = support_weights(zmp, left_x, right_x, left_support, right_support)
    return leg_joint_torques(robot, links, acc, zmp, w, g)
