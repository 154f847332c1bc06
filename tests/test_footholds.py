"""Step timing, the ZMP reference and support flags (planner.chain.footholds; paper §IV.D, Fig. 3).

The ZMP reference is documented as: between the two feet while standing at the start and at
the end, on the stance sole's centre ((toe - heel) / 2 in front of the ankle) during single
support, and moving linearly from the previous stance sole to the next during double support.
The small gaits below are written by hand and every expected value is computed by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.chain.footholds import Gait, Step, build_gait, sample_times, support, zmp_reference
from planner.problem import StepTimes

OFF = 0.0153  # HRP-2: 0.5 (0.1356 - 0.105) m, sole centre in front of the ankle


def hand_gait() -> Gait:
    """Feet start apart (left 0.0, right 0.1). Right swings 0.1 -> 0.3 in (1.1, 1.8) after a
    0.1 s double support; left swings 0.0 -> 0.5 in (2.0, 2.6) after 0.2 s; stands to 4.0 s."""
    steps = (
        Step("right", 0.1, 0.3, t_lift=1.1, t_land=1.8, double=0.1),
        Step("left", 0.0, 0.5, t_lift=2.0, t_land=2.6, double=0.2),
    )
    return Gait(steps, t_end=4.0, x0_left=0.0, x0_right=0.1, zmp_offset=OFF)


def test_zmp_reference_piecewise_values() -> None:
    g = hand_gait()
    t = np.array([0.0, 0.5, 1.0, 1.05, 1.1, 1.5, 1.8, 1.85, 1.9, 2.0, 2.3, 2.6])
    want = np.array(
        [
            0.05,  # standing: between the feet (0.0 and 0.1)
            0.05,
            0.05,  # start of the first double support
            0.025,  # half-way from 0.05 to the left foot (0.0)
            0.0,  # lift-off of the right foot: on the left sole
            0.0,
            0.0,  # right touch-down at 0.3: double support 1.8 -> 2.0
            0.075,  # a quarter of the way 0.0 -> 0.3
            0.15,  # half-way
            0.3,  # left lift-off: on the right sole
            0.3,
            0.3,
        ]
    )
    np.testing.assert_allclose(zmp_reference(g, t), want + OFF, rtol=0, atol=1e-12)


def test_zmp_reference_linear_in_double_support() -> None:
    g = hand_gait()
    t = np.linspace(1.8, 2.0, 41)
    z = zmp_reference(g, t)
    np.testing.assert_allclose(np.diff(z, 2), 0.0, atol=1e-12)  # a straight line
    assert (z[-1] - z[0]) / 0.2 == pytest.approx(0.3 / 0.2, rel=1e-9)  # slope 1.5 m/s


def test_zmp_reference_constant_in_single_support() -> None:
    g = hand_gait()
    t = np.linspace(1.1, 1.8, 50)
    np.testing.assert_allclose(zmp_reference(g, t), OFF, atol=1e-15)
    t = np.linspace(2.0, 2.6, 50)
    np.testing.assert_allclose(zmp_reference(g, t), 0.3 + OFF, atol=1e-15)


def test_zmp_reference_ends_between_the_feet() -> None:
    g = hand_gait()
    # final feet: left 0.5, right 0.3 -> between them 0.4 (plus the sole offset)
    t = np.array([3.1, 3.5, 4.0])
    np.testing.assert_allclose(zmp_reference(g, t), 0.4 + OFF, atol=1e-12)
    # and it goes there monotonically from the last stance sole
    t = np.linspace(2.6, 4.0, 300)
    z = zmp_reference(g, t)
    assert np.all(np.diff(z) >= -1e-15)
    assert z[0] == pytest.approx(0.3 + OFF)


def test_support_flags() -> None:
    g = hand_gait()
    t = np.array([0.0, 1.1, 1.1001, 1.5, 1.7999, 1.8, 2.0, 2.3, 2.6, 3.0])
    right = support(g, "right", t)
    left = support(g, "left", t)
    # swinging strictly between lift-off and touch-down
    np.testing.assert_array_equal(right, [1, 1, 0, 0, 0, 1, 1, 1, 1, 1])
    np.testing.assert_array_equal(left, [1, 1, 1, 1, 1, 1, 1, 0, 1, 1])
    assert support(g, "left", np.zeros(0)).shape == (0,)
    # never both feet in the air
    tt = np.linspace(0, 4, 801)
    assert np.all(support(g, "left", tt) | support(g, "right", tt))


def test_build_gait_timing_by_hand() -> None:
    times = StepTimes(
        normal_single=0.7, normal_double=0.1, over_single=1.5, over_double=0.04, start=2.0, end=1.5
    )
    g = build_gait([("right", 0.2, "approach"), ("left", 0.4, "approach")], times, OFF)
    r, lf = g.steps
    # start 2.0 s, +0.1 double support -> lift 2.1, +0.7 -> land 2.8; then 2.9 / 3.6
    assert (r.foot, r.x_from, r.x_to) == ("right", 0.0, 0.2)
    assert (r.t_lift, r.t_land, r.double) == pytest.approx((2.1, 2.8, 0.1))
    assert (lf.foot, lf.x_from, lf.x_to) == ("left", 0.0, 0.4)
    assert (lf.t_lift, lf.t_land) == pytest.approx((2.9, 3.6))
    assert g.t_end == pytest.approx(3.6 + 0.1 + 1.5)
    assert g.final_x("right") == 0.2 and g.final_x("left") == 0.4
    assert g.zmp_offset == OFF
    # the ZMP reference of this gait, by hand
    t = np.array([1.0, 2.05, 2.5, 2.85, 3.0, 5.2])
    want = np.array([0.0, 0.0, 0.0, 0.1, 0.2, 0.3]) + OFF
    np.testing.assert_allclose(zmp_reference(g, t), want, atol=1e-12)


def test_build_gait_slow_steps() -> None:
    # the step-over steps: the original's 0.04 s double support, and 2.0 s single support
    # (the original had 1.5 s; docs/decisions.md says why the trailing leg needs more)
    times = StepTimes()
    g = build_gait([("right", 0.2, "approach"), ("left", 0.6, "first_over")], times, OFF)
    s = g.steps[1]
    assert (s.double, s.t_land - s.t_lift) == pytest.approx((0.04, 2.0))
    # a normal step keeps its own times
    assert g.steps[0].t_land - g.steps[0].t_lift == pytest.approx(0.7)


def test_sample_times() -> None:
    t = sample_times(1.0, 0.005)
    assert t.size == 201
    assert t[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(np.diff(t), 0.005, atol=1e-15)
