"""Issue 27's physics replay, as far as the groundwork goes: the paper's executable plan
with the frontal plane's lateral sway (planner.chain.lateral_loops, the legs in 3-D)
replayed open loop in MuJoCo (tests/replay3d.py) stays up through the approach and the
step before the obstacle, its soles flat within a few degrees; the same plan with its
lateral sway removed falls sideways in its first single support, as the issue measured.
(An open-loop replay of the 2 s crossing steps needs the balance feedback a real robot
has: see the replay's docstring; not a claim of this test.)"""

from __future__ import annotations

import numpy as np
import pytest
from replay3d import replay

from planner.chain.lateral_loops import lateral_loops, legs_3d
from planner.chain.preview import gains_for
from planner.robot.frontal import hrp2_frontal

pytest.importorskip("mujoco")


def _replayed(p, sway: bool):
    frontal = hrp2_frontal()
    robot, m = p.problem.robot, p.final
    n = m.t.size
    y = (
        lateral_loops(robot, frontal, gains_for(p.problem), p.gait, m).pelvis
        if sway
        else np.zeros(n)
    )
    solved = legs_3d(robot, frontal, m, y)
    return replay(robot, frontal, m.t, solved.pelvis, m.trunk, solved.joints)


def _fall(r) -> float:
    bad = np.flatnonzero(np.abs(r.trunk_roll) > np.radians(10.0))
    return float(r.t[bad[0]]) if bad.size else float("inf")


def test_the_sway_keeps_the_plan_up_and_without_it_the_robot_falls(executable_plan) -> None:
    p = executable_plan
    with_sway, without = _replayed(p, True), _replayed(p, False)
    up, down = _fall(with_sway), _fall(without)
    before = next(s for s in p.gait.steps if s.kind == "before")  # its single support ends
    print(f"\nwith the sway: trunk roll past 10 deg at {up} s; without: at {down:.2f} s")
    assert down < p.gait.steps[1].t_lift  # in the first single support (the issue: 2.3 s)
    assert up > before.t_land
    k = p.t <= before.t_land
    assert np.degrees(np.abs(with_sway.trunk_roll[k]).max()) < 5.0
    for side in ("left", "right"):
        stance = p.final.foot(side).support[k]
        assert np.degrees(with_sway.sole_tilt[side][k][stance].max()) < 5.0
