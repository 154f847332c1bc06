"""Cost of the step-over NLP: close to the analytic plan, tracking the ZMP, smooth.

    J = Σ_k w_k mean_e (q_k(t_e) − q_k^plan(t_e))²          closeness to the plan
      + w_zmp mean_e ((N_e − p_ref,e F_z,e) / (m g))²        ZMP tracking
      + Σ_k v_k (1/W) ∫ (d³q_k/dt³)² dt                     smoothness (jerk)

Each weight is 1 / scale², so every term reads "deviation in units of a scale that is
acceptable" and the three groups are comparable:

- closeness: 1 cm for hip and ankle positions, 0.05 rad (3°) for trunk and foot pitch.
  The refinement should repair what the heuristic approximates (clearance, the ZMP of
  the full multibody model) without redesigning the gait, so moving a coordinate by its
  scale costs as much as 1 cm of ZMP error... — see ``ZMP_SCALE``;
- ZMP: 2 mm. It is the quantity the plan is judged on (the contract's max_zmp_error),
  so it dominates: 2 mm of ZMP error costs as much as moving the hip 1 cm for the whole
  window;
- jerk: 50 m/s³ for positions, 200 rad/s³ for angles, integrated over the window
  (1/W: a mean square). The analytic plan's own jerk is of this order in single support
  (tens of m/s³; the straddle's 40 ms ZMP transfer needs hundreds for a moment), so the
  term does not fight the transfer but removes the wiggles that coarse control points
  could otherwise add; it also keeps the jerk's jumps at the knots small, which is what
  the plan's 5 ms finite-difference ZMP sees of the spline.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

POSITION_SCALE = 0.01  # m
ANGLE_SCALE = 0.05  # rad
ZMP_SCALE = 0.002  # m
JERK_SCALE = 50.0  # m/s³
ANGULAR_JERK_SCALE = 200.0  # rad/s³
ANGLES = (2, 5, 8)  # trunk, foot pitches


def coordinate_weights() -> np.ndarray:
    s = np.full(9, POSITION_SCALE)
    s[list(ANGLES)] = ANGLE_SCALE
    return 1.0 / s**2


def jerk_weights() -> np.ndarray:
    s = np.full(9, JERK_SCALE)
    s[list(ANGLES)] = ANGULAR_JERK_SCALE
    return 1.0 / s**2


def cost(
    q: ca.SX,
    q_ref: ca.SX,
    num: ca.SX,
    den: ca.SX,
    zref: ca.SX,
    jerk: ca.SX,
    interval_weights: np.ndarray,
) -> ca.SX:
    """q, q_ref (9, n_eval); num, den, zref (n_eval,); jerk (n_intervals, 9) constant per
    interval; ``interval_weights`` = interval length / window length."""
    n_eval = q.shape[1]
    w = coordinate_weights()
    dev = q - q_ref
    close = ca.sum1(ca.sum2(ca.mtimes(ca.diag(w), dev * dev))) / n_eval
    e = num - zref * den
    zmp = ca.sumsqr(e) / (n_eval * ZMP_SCALE**2)
    wj = jerk_weights()
    smooth = ca.mtimes(ca.mtimes(ca.DM(interval_weights).T, jerk * jerk), ca.DM(wj))
    return close + zmp + smooth
