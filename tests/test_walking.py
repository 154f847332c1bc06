"""Ordinary walking through both preview loops (planner.chain.walking; Kajita et al., ICRA
2003, Fig. 2).

walk(hrp2): 8 steps of 0.2 m at 0.8 s per step, then a closing step. Reference numbers:
- Kajita 2003 reports, after the second (multibody) loop on HRP-2 walking, a maximum ZMP error of
  1.2 cm in x: the final error here must be below that;
- the second loop exists to cancel most of the first loop's multibody ZMP error: at least 5x;
- HRP-2's knee minimum flexion q_min = 15 deg (2006 feasibility check), the feet end side by side
  at 8 x 0.2 = 1.6 m, the ZMP reference centred on the sole 0.5 (0.1356 - 0.105) = 0.0153 m in
  front of the ankle.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.chain.walking import WalkResult, walk
from planner.robot.builtin import get_builtin
from planner.robot.kinematics import joints_from_angles


@pytest.fixture(scope="module")
def result() -> WalkResult:
    return walk(get_builtin("hrp2"))


def test_second_loop_cancels_most_of_the_error(result: WalkResult) -> None:
    e1, e2 = result.max_error_first, result.max_error_final
    print(f"max multibody ZMP error: loop 1 {e1 * 1e3:.2f} mm, loop 2 {e2 * 1e3:.2f} mm")
    print(f"ratio {e1 / e2:.1f}")
    # values recomputed independently from the arrays
    zref = result.zmp_ref
    assert e1 == pytest.approx(float(np.max(np.abs(result.loops.mb_first.zmp - zref))), abs=0)
    assert e2 == pytest.approx(float(np.max(np.abs(result.loops.mb_final.zmp - zref))), abs=0)
    assert 0.005 < e1 < 0.05  # the cart-table is a real approximation: mm to cm
    assert e2 < 0.012  # Kajita 2003: 1.2 cm after the second loop
    assert e2 * 5 <= e1


def test_gait_geometry(result: WalkResult) -> None:
    g = result.gait
    assert len(g.steps) == 9  # 8 steps and the closing step
    assert [s.x_to for s in g.steps[:8]] == pytest.approx([0.2 * i for i in range(1, 9)])
    assert g.final_x("left") == pytest.approx(1.6) and g.final_x("right") == pytest.approx(1.6)
    periods = np.diff([s.t_land for s in g.steps[:8]])
    np.testing.assert_allclose(periods, 0.8, atol=1e-9)  # 0.8 s per step
    assert result.t[1] - result.t[0] == pytest.approx(0.005)


def test_final_cog_over_the_final_feet(result: WalkResult) -> None:
    mb = result.loops.mb_final
    cx, cz = float(mb.cog_x[-1]), float(mb.cog_z[-1])
    print(
        f"final CoG ({cx:.4f}, {cz:.4f}) m; feet at 1.6 m, ZMP reference {result.zmp_ref[-1]:.4f}"
    )
    assert cx == pytest.approx(1.6 + 0.0153, abs=5e-3)  # over the sole centres
    assert cz == pytest.approx(0.814, abs=2e-3)  # back at the standing height
    # at rest: the last 0.5 s barely move
    tail = mb.cog_x[-100:]
    assert float(np.ptp(tail)) < 2e-3


def test_knees_bent_forward_everywhere(result: WalkResult) -> None:
    pose = result.loops.pose_final
    for leg in (pose.left, pose.right):
        knee = np.asarray(joints_from_angles(pose.trunk, leg).knee)
        assert knee.shape == result.t.shape
        assert np.all(knee > 0.0)
        assert float(knee.min()) >= math.radians(15.0)  # q_min


def test_feet_follow_their_tracks(result: WalkResult) -> None:
    # The stance foot stays flat on the floor: ankle 0.105 m above it while supporting.
    m = result.loops.final
    for side in ("left", "right"):
        f = m.foot(side)
        np.testing.assert_allclose(f.z[f.support], 0.105, rtol=0, atol=1e-12)
        assert float(f.z.max()) == pytest.approx(0.105 + 0.05, abs=1e-3)  # 5 cm swing apex


def test_bad_walk_input_raises() -> None:
    # Far too long steps: the hip cannot reach both feet -> a ValueError (KinematicsError).
    with pytest.raises(ValueError):
        walk(get_builtin("hrp2"), n_steps=2, step_length=1.5)
