"""planner.chain.motion: the low crossing swings, the second stage's other warm start."""

from __future__ import annotations

import numpy as np
from conftest import PAPER_REQUEST

import planner.api as api
from planner.chain.delta import check_feasibility
from planner.chain.footholds import gait_for
from planner.chain.motion import LOW_LIFT, LOW_RISE, low_crossing_swings, normal_swing_tracks


def _base():
    from planner.chain.footholds import sample_times
    from planner.chain.motion import Motion

    problem = api._problem(api.parse_request(PAPER_REQUEST))
    gait = gait_for(problem, check_feasibility(problem))
    t = sample_times(gait.t_end, problem.sample_time)
    tracks = normal_swing_tracks(problem.robot, gait, t, 0.05)
    hip = np.full(t.shape, 0.6)
    return problem, gait, Motion(t, np.linspace(0, 2, t.size), hip, 0 * t, *tracks.values())


def test_low_swings_cross_flat_at_their_height_and_change_nothing_else() -> None:
    problem, gait, m = _base()
    robot, top = problem.robot, problem.boundary.top
    low = low_crossing_swings(robot, gait, m, top)
    crossing = [s for s in gait.steps if s.kind in ("first_over", "second_over")]
    assert len(crossing) == 2
    changed = {"left": np.zeros(m.t.size, bool), "right": np.zeros(m.t.size, bool)}
    for s in crossing:
        f = low.foot(s.foot)
        span = (m.t >= s.t_lift) & (m.t <= s.t_land)
        changed[s.foot] |= span
        u = (m.t[span] - s.t_lift) / (s.t_land - s.t_lift)
        x, z = f.x[span], f.z[span]
        # rest to rest from lift-off to touch-down, never backwards
        assert abs(x[0] - s.x_from) < 1e-12 and abs(x[-1] - s.x_to) < 1e-12
        assert (np.diff(x) >= -1e-12).all()
        # on the floor at both ends, the sole LOW_LIFT above the boundary in between
        assert abs(z[0] - robot.ankle_height) < 1e-12 and abs(z[-1] - robot.ankle_height) < 1e-12
        mid = (u >= LOW_RISE) & (u <= 1 - LOW_RISE)
        np.testing.assert_allclose(z[mid] - robot.ankle_height, top + LOW_LIFT, atol=1e-12)
        assert (z <= robot.ankle_height + top + LOW_LIFT + 1e-12).all()
        assert (f.pitch[span] == 0.0).all()
        # smooth: the rise starts at rest (no jump of speed at lift-off)
        assert z[1] - z[0] < 1e-5  # (a linear rise: about 1e-3 m per sample)
    for side in ("left", "right"):
        a, b = m.foot(side), low.foot(side)
        keep = ~changed[side]
        for name in ("x", "z", "pitch"):
            np.testing.assert_array_equal(getattr(a, name)[keep], getattr(b, name)[keep])
        np.testing.assert_array_equal(a.support, b.support)
    np.testing.assert_array_equal(low.hip_x, m.hip_x)
    np.testing.assert_array_equal(low.hip_z, m.hip_z)
