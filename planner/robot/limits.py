"""Joint limits and the floor: the constraints a leg motion must meet besides clearance.

Pitch joints as the robot reads them (contract): hip = φ_trunk − φ_thigh,
knee = φ_thigh − φ_shank, ankle = φ_shank − φ_foot. The knee's bounds are distances from
hip to ankle (reach with q_min, fold with the knee limit) and are handled where the
ankle is planned; here: the hip's range (the thigh's angle), the ankle's range (met by
turning the swing foot with the shank, :func:`foot_within_ankle_limits`) and the sole
above the floor.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from planner.robot.model import RobotModel

ANKLE_MARGIN = 0.02  # rad, kept from the ankle limits when the foot is turned
FOOT_SMOOTH = 0.1  # s, window that smooths the foot's turn where a limit binds


def thigh_excess(robot: RobotModel, trunk: np.ndarray | float, thigh: np.ndarray) -> np.ndarray:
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
    the multibody ZMP (measured: 3.7 mm on a 0.18 x 0.02 m obstacle).

    Next to a resting sample the turn fades in (and out) over FOOT_SMOOTH, and so does the
    margin, so that a foot whose ankle rests inside the margin does not jump into its
    turn at the first free sample (it did by 2 deg, the toe going 4.7 mm under the floor,
    on a long straddle's rear foot): there only the range itself is kept, by the clip."""
    lo, hi = robot.joint_limits.ankle
    shank = np.asarray(shank, dtype=float)
    p_lo, p_hi = shank - hi + ANKLE_MARGIN, shank - lo - ANKLE_MARGIN
    if not (np.clip(pitch, p_lo, p_hi) - pitch).any():  # most calls: nothing to turn
        return np.asarray(pitch, dtype=float).copy()
    fade = _fade(np.asarray(free, dtype=bool), max(1, round(FOOT_SMOOTH / T)))
    margin = ANKLE_MARGIN * fade
    p_lo, p_hi = shank - hi + margin, shank - lo - margin
    r = np.clip(pitch, p_lo, p_hi) - pitch
    if not r.any():
        return np.asarray(pitch, dtype=float).copy()
    n = max(1, round(FOOT_SMOOTH / (2 * T)))  # the two stages together span ±FOOT_SMOOTH
    w = _hann(n)

    def envelope(v: np.ndarray, running: Any) -> np.ndarray:
        m = running(v, 2 * n + 1, mode="nearest")
        edged = np.concatenate((np.full(n, m[0]), m, np.full(n, m[-1])))  # np.pad "edge"
        return np.convolve(edged, w, mode="valid")

    # A side with nothing to turn has a zero envelope: it is left out (most swings meet
    # one limit only), the sum is the same.
    turn = np.zeros(r.shape)
    if (r > 0.0).any():
        turn += envelope(np.maximum(r, 0.0), maximum_filter1d)
    if (r < 0.0).any():
        turn += envelope(np.minimum(r, 0.0), minimum_filter1d)
    # The bound stays as a safety net (a no-op unless both limits bind within FOOT_SMOOTH,
    # or the ankle leaves its range right next to a rest end).
    out = np.clip(pitch + fade * turn, p_lo, p_hi)
    return np.where(free, out, pitch)


def _fade(free: np.ndarray, n: int) -> np.ndarray:
    """0 at the resting (not free) samples, rising smoothly (smoothstep) to 1 within n
    samples of them; 1 everywhere when no sample rests."""
    rest = np.flatnonzero(~free)
    if rest.size == 0:
        return np.ones(free.shape)
    k = np.arange(free.size)
    i = np.searchsorted(rest, k)
    before = np.where(i > 0, k - rest[np.maximum(i - 1, 0)], free.size)
    after = np.where(i < rest.size, rest[np.minimum(i, rest.size - 1)] - k, free.size)
    s = np.minimum(np.minimum(before, after) / n, 1.0)
    return s * s * (3.0 - 2.0 * s)


@lru_cache(maxsize=16)
def _hann(n: int) -> np.ndarray:
    """The Hann window of half-width n the envelope is averaged with (sums to 1)."""
    w = np.hanning(2 * n + 3)[1:-1]
    w /= w.sum()
    w.flags.writeable = False
    return w


def sole_height(robot: RobotModel, ax: np.ndarray, az: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Lowest point (m) of the foot outline above the floor, per sample."""
    c, s = np.cos(pitch), np.sin(pitch)
    # np.minimum point by point: the same values as a min over a [..., point] axis,
    # without numpy's slow reduction over a short last axis (the adapter calls this often).
    low = None
    for px, pz in robot.outlines.foot:
        z = az + s * float(px) + c * float(pz)
        low = z if low is None else np.minimum(low, z)
    return np.asarray(low)
