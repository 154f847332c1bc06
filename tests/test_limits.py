"""planner.robot.limits: the swing foot turned to keep the ankle within its range, smoothly."""

from __future__ import annotations

import numpy as np

from planner.robot.builtin import get_builtin
from planner.robot.limits import ANKLE_MARGIN, FOOT_SMOOTH, foot_within_ankle_limits, sole_height

ROBOT = get_builtin("hrp2")
T = 0.005


def _folded_shank(n: int = 600, excess: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """A shank that swings past what a flat foot's ankle allows by ``excess`` rad
    (a smooth bump over 1 s in the middle of 3 s), and a flat foot."""
    hi = ROBOT.joint_limits.ankle[1]
    t = np.arange(n) * T
    s = np.clip((t - 1.0) / 1.0, 0.0, 1.0)
    bump = np.sin(np.pi * s) ** 2
    # ankle = shank − foot: with a flat foot the ankle reads the shank angle
    shank = (hi - ANKLE_MARGIN + excess) * bump
    return shank, np.zeros(n)


def test_the_ankle_stays_in_range_with_a_margin() -> None:
    shank, pitch = _folded_shank()
    free = np.ones(shank.shape, dtype=bool)
    out = foot_within_ankle_limits(ROBOT, shank, pitch, T, free)
    lo, hi = ROBOT.joint_limits.ankle
    ankle = shank - out
    assert ankle.max() <= hi - ANKLE_MARGIN + 1e-12
    assert ankle.min() >= lo + ANKLE_MARGIN - 1e-12
    # the foot is turned only around the stretch that needs it (±FOOT_SMOOTH)
    need = shank - (hi - ANKLE_MARGIN) > 0
    k = np.flatnonzero(need)
    reach = round(FOOT_SMOOTH / T) + 1
    np.testing.assert_array_equal(out[: k[0] - reach], 0.0)
    np.testing.assert_array_equal(out[k[-1] + reach + 1 :], 0.0)


def test_the_turn_is_smooth_no_velocity_jump() -> None:
    """The turn is a Hann average of a running maximum M, so its second difference is
    at most max|M| · Σ|Δ²w| (w the window): no kink where the limit starts to bind,
    unlike a clip (whose second difference there is of the order of the turn's slope)."""
    shank, pitch = _folded_shank()
    out = foot_within_ankle_limits(ROBOT, shank, pitch, T, np.ones(shank.shape, dtype=bool))
    n = max(1, round(FOOT_SMOOTH / (2 * T)))
    w = np.hanning(2 * n + 3)[1:-1]
    w /= w.sum()
    bound = 0.3 * np.abs(np.diff(np.concatenate([[0.0], w, [0.0]]), 2)).sum()
    assert np.abs(np.diff(out, 2)).max() <= bound + 1e-12
    # a clip of the same need has a kink many times larger
    hi = ROBOT.joint_limits.ankle[1]
    clipped = np.minimum(0.0, (hi - ANKLE_MARGIN) - shank) * -1.0
    assert np.abs(np.diff(clipped, 2)).max() > 3 * np.abs(np.diff(out, 2)).max()


def test_only_free_samples_change_and_no_need_changes_nothing() -> None:
    shank, pitch = _folded_shank()
    free = np.ones(shank.shape, dtype=bool)
    free[250:260] = False
    out = foot_within_ankle_limits(ROBOT, shank, pitch, T, free)
    np.testing.assert_array_equal(out[250:260], pitch[250:260])
    calm = 0.1 * shank / shank.max()  # well inside the range
    got = foot_within_ankle_limits(ROBOT, calm, pitch + 0.05, T, np.ones(shank.shape, dtype=bool))
    np.testing.assert_array_equal(got, pitch + 0.05)


def test_sole_height_of_a_flat_and_a_pitched_foot() -> None:
    za = ROBOT.ankle_height
    np.testing.assert_allclose(sole_height(ROBOT, 0.0, za, 0.0), 0.0, atol=1e-12)
    # toe up by 10 deg: the heel corner (−heel, −za) is the lowest point
    a = np.radians(10.0)
    heel = ROBOT.foot.heel
    expected = za + np.sin(a) * -heel + np.cos(a) * -za
    np.testing.assert_allclose(sole_height(ROBOT, 0.0, za, a), expected, atol=1e-12)


def test_the_turn_fades_in_from_a_rest_end() -> None:
    """A leg whose ankle rests inside the margin (but within its range) and then needs a
    turn at once (the rear foot of a long straddle): the turn starts from zero with no
    jump at the rest end, the ankle stays within its range, and the margin is kept
    FOOT_SMOOTH after the rest end. (The foot used to turn by the whole need at the first
    free sample: a 2 deg step that put the toe 4.7 mm under the floor.)"""
    hi = ROBOT.joint_limits.ankle[1]
    n = 200
    k = np.arange(n)
    shank = hi - 0.5 * ANKLE_MARGIN + 0.002 * k * T / 0.1  # 1 mrad per 50 ms further out
    pitch = np.zeros(n)
    free = k > 0  # rests at the first sample
    out = foot_within_ankle_limits(ROBOT, shank, pitch, T, free)
    assert out[0] == 0.0
    step = np.abs(np.diff(out))
    assert step[0] <= 0.01 * ANKLE_MARGIN  # no jump: the old first step was ~ANKLE_MARGIN / 2
    ankle = shank - out
    assert ankle.max() <= hi + 1e-12
    m = k * T >= FOOT_SMOOTH
    assert ankle[m].max() <= hi - ANKLE_MARGIN + 1e-12
    assert np.abs(np.diff(out, 2)).max() < 0.1 * ANKLE_MARGIN  # smooth, not a kink
