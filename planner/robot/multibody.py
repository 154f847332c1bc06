"""The 7-link multibody ZMP (paper §III, Fig. 2; Kajita 2003).

Multibody ZMP in the sagittal plane, from Newton-Euler about the ground point (p, 0):
    p = [Σ m_i (z̈_i + g) x_i − Σ m_i ẍ_i z_i + Σ I_i φ̈_i] / Σ m_i (z̈_i + g),
with (x_i, z_i) the link CoMs and φ_i the absolute link angles, counter-clockwise
positive in the x-z drawing (a body pitching back, φ̈ > 0, pushes the ZMP forward).
:func:`zmp_terms` returns numerator and denominator apart so that the optimiser can
use the well-conditioned row "numerator − p · denominator = 0" (divided by m g).

Second derivatives of sampled link motion: central second differences
(x[k+1] − 2 x[k] + x[k−1]) / T² inside, second-order one-sided
(2 x0 − 5 x1 + 4 x2 − x3) / T² at both ends.
The second preview loop on ΔZMP is :mod:`planner.chain.second_loop`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from planner.robot.kinematics import LinkState, Num, Pose, link_states
from planner.robot.model import G, RobotModel


def second_derivative(y: np.ndarray, T: float) -> np.ndarray:
    """d²y/dt² of uniformly sampled ``y`` (along axis 0) by the scheme in the docstring."""
    y = np.asarray(y, dtype=float)
    if y.shape[0] < 4:
        raise ValueError("need at least 4 samples for second derivatives")
    out = np.empty_like(y)
    out[1:-1] = y[2:] - 2.0 * y[1:-1] + y[:-2]
    out[0] = 2.0 * y[0] - 5.0 * y[1] + 4.0 * y[2] - y[3]
    out[-1] = 2.0 * y[-1] - 5.0 * y[-2] + 4.0 * y[-3] - y[-4]
    return out / (T * T)


def zmp_terms(
    links: Sequence[LinkState],
    acc: Sequence[tuple[Num, Num, Num]],
    g: float = G,
) -> tuple[Num, Num]:
    """Numerator and denominator of the multibody ZMP (the module formula).

    ``acc[i]`` = (ẍ_i, z̈_i, φ̈_i) of link i's CoM and angle. Works on floats, arrays and
    CasADi symbols alike."""
    num: Num = 0.0
    den: Num = 0.0
    for ls, (ax, az, aphi) in zip(links, acc, strict=True):
        x, z = ls.com()
        m = ls.link.mass
        fz = m * (az + g)
        num = num + fz * x - m * ax * z + ls.link.inertia * aphi
        den = den + fz
    return num, den


@dataclass(frozen=True)
class MultibodyMotion:
    cog_x: np.ndarray  # m
    cog_z: np.ndarray  # m
    zmp: np.ndarray  # m, multibody ZMP x
    fz: np.ndarray  # N, total vertical ground reaction


def multibody(robot: RobotModel, pose: Pose, T: float, g: float = G) -> MultibodyMotion:
    """CoG and multibody ZMP of a sampled motion (arrays in ``pose``, sample time T)."""
    links = link_states(robot, pose)
    coms = [ls.com() for ls in links]
    # One finite-difference call over all 7 links x (x, z, phi) at once.
    stacked = np.stack(
        [np.asarray(c[0], float) for c in coms]
        + [np.asarray(c[1], float) for c in coms]
        + [np.broadcast_to(np.asarray(ls.phi, float), np.shape(coms[0][0])) for ls in links],
        axis=1,
    )
    acc = second_derivative(stacked, T)
    n = len(links)
    acc_t = [(acc[:, i], acc[:, n + i], acc[:, 2 * n + i]) for i in range(n)]
    num, den = zmp_terms(links, acc_t, g)
    m = robot.total_mass
    cx = sum(ls.link.mass * c[0] for ls, c in zip(links, coms, strict=True)) / m
    cz = sum(ls.link.mass * c[1] for ls, c in zip(links, coms, strict=True)) / m
    # (a sum over links is typed as possibly a float; it is an array of the samples)
    return MultibodyMotion(
        cog_x=np.asarray(cx, float), cog_z=np.asarray(cz, float), zmp=num / den, fz=den
    )
