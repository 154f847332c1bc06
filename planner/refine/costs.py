"""Cost of the step-over NLP: close to the analytic plan, tracking the ZMP, smooth.

    J = Σ_k w_k mean_e (q_k(t_e) − q_k^plan(t_e))²          closeness to the plan
      + w_zmp mean_e ((N_e − p_ref,e F_z,e) / (m g))²        ZMP tracking
      + Σ_k v_k Σ_i (h_i / W) (d³q_k/dt³ at interval i)²     smoothness (jerk)

Each weight is 1 / scale², so every term reads "deviation in units of what is
acceptable", and the groups are comparable:

- closeness, scale 1 cm for the hip position and 0.01 rad for thigh and shank angles (a
  0.6° change moves knee and ankle by 3 to 6 mm, like 1 cm of hip), 0.05 rad (3°) for
  trunk pitch and foot angles, which the analytic plan sets freely. The refinement should
  repair what the heuristic approximates (clearance, knee reach, the ZMP of the full
  multibody model) without redesigning the gait the client was shown;
- ZMP tracking, scale 2 mm: the quantity the plan is judged on (max_zmp_error), so it
  dominates — 2 mm of ZMP error over the window costs as much as moving the hip 1 cm;
- jerk, scale 50 m/s³ (positions) and 200 rad/s³ (angles), a mean square over the window.
  The analytic plan's own jerk is of this order in single support (the straddle's 40 ms
  ZMP transfer needs hundreds for a moment), so the term does not fight the transfer but
  removes the wiggles that free control points could otherwise add.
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
    """1 / scale² per coordinate (hip x, z, trunk, then thigh, shank, foot per leg)."""
    s = np.full(9, POSITION_SCALE)  # hip: m; thighs and shanks: rad (see the docstring)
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
