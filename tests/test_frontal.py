"""HRP-2's numbers in the frontal plane (planner.robot.frontal, issue 27 item 1 groundwork)
against the values its public hrp2_14 URDF and jrl-walkgen publish, and the right leg's
mirrored ranges."""

from __future__ import annotations

import math

import pytest

from planner.robot.frontal import ROLL_JOINTS, hrp2_frontal


def test_hrp2s_published_frontal_numbers() -> None:
    f = hrp2_frontal()
    assert (f.hip_width, f.step_width) == (0.12, 0.19)
    assert f.inner + f.outer == pytest.approx(0.138)  # the sole's width
    assert f.joints is not None and set(f.joints) == set(ROLL_JOINTS)
    published = {  # left leg: range (deg), speed (rad/s), effort (N m)
        "hip_yaw": ((-30.0, 45.0), 3.54108, 86.2),
        "hip_roll": ((-20.0, 35.0), 3.80952, 175.4),
        "ankle_roll": ((-35.0, 20.0), 9.14286, 73.1),
    }
    for name, ((lo, hi), speed, effort) in published.items():
        j = f.joints[name]
        assert j.range("left") == pytest.approx((math.radians(lo), math.radians(hi)))
        assert j.range("right") == pytest.approx((math.radians(-hi), math.radians(-lo)))
        assert (j.speed, j.torque) == (speed, effort)
