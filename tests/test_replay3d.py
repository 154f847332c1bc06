"""Issue 27's physics replay: the paper's plan in 3-D (``plane: "3d"``, the document's
motion: the second stage's sagittal plan, its lateral sway and the 3-D legs) replayed open
loop in MuJoCo (tests/replay3d.py) stays up to its last sample with its stance soles flat,
the contact centre of pressure near the planned ZMP in x and y; the same plan with its
lateral sway removed falls sideways in its first single support, as the issue measured
(bench/replay3d.py draws both: docs/img/replay3d.png)."""

from __future__ import annotations

import numpy as np
import pytest
from replay3d import plan_motion, replay

pytest.importorskip("mujoco")


def _replayed(p, sway: bool):
    pelvis, joints = plan_motion(p, sway)
    m = p.final
    return replay(p.problem.robot, p.problem.robot.frontal, m.t, pelvis, m.trunk, joints)


def _fall(r) -> float:
    bad = np.flatnonzero(np.abs(r.trunk_roll) > np.radians(10.0))
    return float(r.t[bad[0]]) if bad.size else float("inf")


@pytest.fixture(scope="module")
def replays(plan_3d):
    return _replayed(plan_3d, True), _replayed(plan_3d, False)


def test_the_plan_stays_up_with_its_soles_flat_and_without_its_sway_falls(plan_3d, replays) -> None:
    p, (with_sway, without) = plan_3d, replays
    print(f"\nwithout the sway: trunk roll past 10 deg at {_fall(without):.2f} s")
    first = p.gait.steps[0]
    k = (p.t >= first.t_lift) & (p.t <= first.t_land)  # the first single support
    assert np.degrees(np.abs(without.trunk_roll[k]).max()) > 3.0  # rolling over the sole's edge
    assert _fall(without) < p.gait.steps[1].t_land  # down in the next step (measured 2.98 s)
    assert np.degrees(np.abs(with_sway.trunk_roll).max()) < 2.0  # measured 0.38
    for side in ("left", "right"):
        stance = p.final.foot(side).support
        assert np.degrees(with_sway.sole_tilt[side][stance].max()) < 1.0  # measured 0.42
    # the floating base where the plan put it, to the end (a fall or a slide would not be)
    base = np.stack([p.final.hip_x, p.lateral.hip, p.final.hip_z], axis=1)
    assert np.abs(with_sway.pelvis - base).max() < 0.05


def test_the_centre_of_pressure_follows_the_planned_zmp_in_x_and_y(plan_3d, replays) -> None:
    p, (with_sway, without) = plan_3d, replays
    planned = np.stack([p.mb_final.zmp, p.lateral.zmp], axis=1)

    def median_error(r) -> np.ndarray:
        ok = ~np.isnan(r.cop[:, 0])
        return np.median(np.abs(r.cop[ok] - planned[ok]), axis=0)

    e, e0 = median_error(with_sway), median_error(without)
    print(f"\nCoP - planned ZMP, median (x, y): {e.round(4)} m; without the sway {e0.round(4)}")
    assert (e < 0.02).all()  # measured 9 and 15 mm (single supports 13 and 15, double 4 and 5)
    assert e0[1] > 5 * e[1]
