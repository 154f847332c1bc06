"""The frontal plane's two loops (planner.chain.lateral_loops, issue 27 groundwork) on the
paper's executable plan, HRP-2 with its feet 0.19 m apart: the lateral multibody ZMP of the
3-D legs follows the lateral reference to Kajita's 0.4 cm once the loops have run, stays
well inside the soles, and the roll joints stay inside HRP-2's ranges (hrp2_14 URDF,
LLEG_JOINT1 and JOINT5; the right leg mirrored)."""

from __future__ import annotations

import numpy as np
import pytest

from planner.chain.lateral import hrp2_frontal, lateral_support
from planner.chain.lateral_loops import lateral_loops
from planner.chain.preview import gains_for

HIP_ROLL_LEFT = np.radians([-20.0, 35.0])
ANKLE_ROLL_LEFT = np.radians([-35.0, 20.0])


@pytest.fixture(scope="module")
def loops(executable_plan):
    p = executable_plan
    frontal = hrp2_frontal()
    out = lateral_loops(p.problem.robot, frontal, gains_for(p.problem), p.gait, p.final)
    return p, frontal, out


def test_the_lateral_zmp_follows_its_reference_after_the_loops(loops) -> None:
    p, frontal, L = loops
    inner = slice(6, -6)  # the one-sided differences at the standing ends
    first = np.abs(L.zmp_first - L.zmp_ref)[inner].max()
    after = np.abs(L.zmp - L.zmp_ref)[inner].max()
    assert after < 0.004 < first  # Kajita 2003: 0.4 cm; loop 1 alone: 3.5 cm
    lo, hi = lateral_support(p.gait, frontal, p.t)
    margin = np.minimum(L.zmp - lo, hi - L.zmp)[inner]
    assert margin.min() > 0.04  # centimetres inside the soles sideways


def test_the_roll_joints_stay_in_hrp2s_ranges(loops) -> None:
    _, _, L = loops
    for side, sign in (("left", 1.0), ("right", -1.0)):
        for q, (lo, hi) in (
            (L.hip_roll[side], HIP_ROLL_LEFT),
            (L.ankle_roll[side], ANKLE_ROLL_LEFT),
        ):
            lo_s, hi_s = (lo, hi) if sign > 0 else (-hi, -lo)
            assert lo_s < q.min() and q.max() < hi_s, (side, np.degrees([q.min(), q.max()]))
    assert L.overreach == 0.0  # every 3-D leg reaches its ankle
    assert np.abs(L.pelvis).max() < 0.11  # the sway: about 10 cm, over the stance foot
