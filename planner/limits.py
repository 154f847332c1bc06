"""Joint limits and the floor: the constraints a leg motion must meet besides clearance.

Pitch joints as the robot reads them (contract): hip = φ_trunk − φ_thigh,
knee = φ_thigh − φ_shank, ankle = φ_shank − φ_foot. The knee's bounds are distances from
hip to ankle (reach with q_min, fold with the knee limit) and are handled where the
ankle is planned; here: the hip's range (the thigh's angle), the ankle's range (met by
turning the swing foot with the shank, :func:`foot_within_ankle_limits`) and the sole
above the floor.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from planner.robot import RobotModel

ANKLE_MARGIN = 0.02  # rad, kept from the ankle limits when the foot is turned
FOOT_SMOOTH = 0.1  # s, window that smooths the foot's turn where a limit binds


def thigh_excess(robot: RobotModel, trunk: np.ndarray, thigh: np.ndarray) -> np.ndarray:
    """Signed amount (rad) the thigh is beyond the hip's range (0 inside): positive when
    the thigh must turn counter-clockwise (forward) to come back."""
    lo, hi = robot.joint_limits.hip
    hip = np.asarray(trunk) - np.asarray(thigh)
    return np.where(hip > hi, hip - hi, np.where(hip < lo, hip - lo, 0.0))


def foot_within_ankle_limits(
    robot: RobotModel, shank: np.ndarray, pitch: np.ndarray, T: float, free: np.ndarray
) -> np.ndarray:
    """The swing foot's angle turned, where needed, so that the ankle joint stays within
    its range (a folded leg points its shank up and back: a flat foot would need an
    impossible ankle). Only samples where ``free`` (the foot in the air) are changed.

    The turn needed per sample, r, is covered by a smooth envelope: its running maximum
    over ±FOOT_SMOOTH / 2 (minimum for turns the other way), averaged by a Hann window of
    the same half-width. Every sample the window averages has seen r at the centre sample, so
    the envelope is at least r there: the limit holds without a final clip, whose kinks
    (a jump in the foot's angular velocity) put single-sample spikes of several mm into
    the multibody ZMP (measured: 3.7 mm on a 0.18 x 0.02 m obstacle)."""
    lo, hi = robot.joint_limits.ankle
    shank = np.asarray(shank, dtype=float)
    p_lo, p_hi = shank - hi + ANKLE_MARGIN, shank - lo - ANKLE_MARGIN
    r = np.clip(pitch, p_lo, p_hi) - pitch
    if not r.any():
        return np.asarray(pitch, dtype=float).copy()
    n = max(1, round(FOOT_SMOOTH / (2 * T)))  # the two stages together span ±FOOT_SMOOTH
    w = np.hanning(2 * n + 3)[1:-1]
    w /= w.sum()

    def envelope(v: np.ndarray, running: Any) -> np.ndarray:
        m = running(v, 2 * n + 1, mode="nearest")
        return np.convolve(np.pad(m, n, mode="edge"), w, mode="valid")

    turn = envelope(np.maximum(r, 0.0), maximum_filter1d)
    turn += envelope(np.minimum(r, 0.0), minimum_filter1d)
    # The bound stays as a safety net (a no-op unless both limits bind within FOOT_SMOOTH).
    out = np.clip(pitch + turn, p_lo, p_hi)
    return np.where(free, out, pitch)


def sole_height(robot: RobotModel, ax: np.ndarray, az: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Lowest point (m) of the foot outline above the floor, per sample."""
    foot = np.asarray(robot.outlines.foot, dtype=float)
    c, s = np.cos(pitch)[..., None], np.sin(pitch)[..., None]
    return (np.asarray(az)[..., None] + s * foot[:, 0] + c * foot[:, 1]).min(axis=-1)
