"""Cost of the step-over NLP: small corrections, good ZMP tracking, smooth corrections.

    J = Σ_k w_k (1/W) ∫ δ_k(t)² dt                       closeness to the analytic plan
      + w_zmp (1/W) Σ_e τ_e ((N_e − p_ref,e F_z,e) / (m g))²   ZMP tracking
      + Σ_k v_k (1/W) ∫ (d³δ_k/dt³)² dt                   smoothness (jerk of δ)

over the window of length W (δ: the correction of coordinate k; τ_e: the span of time a
ZMP node stands for, so the sum is a quadrature of the time integral). The first and
last terms are exact quadratic forms of the control points (Gram matrices of the
B-spline basis), a constant Hessian. Each weight is 1 / scale², so every term reads
"deviation in units of what is acceptable", and the groups are comparable:

- closeness, scale 1 cm for the hip and ankle positions, 0.05 rad (3°) for the trunk and
  foot pitches, which the analytic plan sets freely. The refinement should repair what
  the heuristic approximates (the ZMP of the full multibody model, knee reach,
  clearance) without redesigning the gait the client was shown;
- ZMP tracking, scale 2 mm: the quantity the plan is judged on (max_zmp_error), so it
  dominates — 2 mm of ZMP error over the window costs as much as moving the hip 1 cm;
- jerk of the correction, scale 2 m/s³ (positions) and 10 rad/s³ (angles): a 1 cm bump
  over 0.5 s has a jerk of about 1 m/s³, so this lets the correction follow the ZMP
  error's slow shape but not wiggle between nodes (where nothing else constrains it).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

POSITION_SCALE = 0.01  # m
ANGLE_SCALE = 0.05  # rad
ZMP_SCALE = 0.002  # m
JERK_SCALE = 2.0  # m/s³
ANGULAR_JERK_SCALE = 10.0  # rad/s³
ANGLES = (2, 5, 8)  # trunk, foot pitches


def coordinate_weights() -> np.ndarray:
    """1 / scale² per coordinate (hip x, z, trunk, then ankle x, z, foot per leg)."""
    s = np.full(9, POSITION_SCALE)
    s[list(ANGLES)] = ANGLE_SCALE
    return 1.0 / s**2


def jerk_weights() -> np.ndarray:
    s = np.full(9, JERK_SCALE)
    s[list(ANGLES)] = ANGULAR_JERK_SCALE
    return 1.0 / s**2


def gram(grid, deriv: int) -> np.ndarray:
    """(n_ctrl, n_ctrl) ∫ B_i^(d) B_j^(d) dt over the window (5-point Gauss per interval:
    exact for the quartic's squares)."""
    xg, wg = np.polynomial.legendre.leggauss(5)
    a, b = grid.breaks[:-1], grid.breaks[1:]
    t = (0.5 * (b - a)[:, None] * xg[None, :] + 0.5 * (a + b)[:, None]).reshape(-1)
    w = (0.5 * (b - a)[:, None] * wg[None, :]).reshape(-1)
    B = grid.basis(t, deriv)
    return B.T @ (w[:, None] * B)


def quadratic_cost(grid, S: np.ndarray, duration: float) -> np.ndarray:
    """H with closeness + jerk = x_m' H x_m for the motion variables x_m (S: scatter from
    x_m to the column-major control points)."""
    G0, G3 = gram(grid, 0), gram(grid, 3)
    w, v = coordinate_weights(), jerk_weights()
    blocks = np.zeros((9 * grid.n_ctrl, 9 * grid.n_ctrl))
    n = grid.n_ctrl
    for k in range(9):
        blocks[k * n : (k + 1) * n, k * n : (k + 1) * n] = (w[k] * G0 + v[k] * G3) / duration
    return S.T @ blocks @ S


def zmp_cost(num: ca.SX, den: ca.SX, zref: ca.SX, weights: np.ndarray, duration: float) -> ca.SX:
    """Tracking term over the ZMP nodes (``weights``: s per node)."""
    e = num - zref * den
    return ca.dot(ca.DM(weights / (duration * ZMP_SCALE**2)), e * e)
