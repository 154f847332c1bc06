"""The legs against the safety boundary (paper §IV.A, eqs. 2-3, Fig. 4) on every sample.

Every leg outline (thigh, shank, foot) of both legs outside the safety boundary, the
smallest distance to the obstacle itself, and how high the swing soles go over it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planner.chain.motion import Motion
from planner.checks.support import SIDES
from planner.robot.collision import (
    Boundary,
    leg_segments_xz,
    min_segments_box_distance,
    segments_xz_hit_box,
)
from planner.robot.kinematics import Pose
from planner.robot.limits import sole_height
from planner.robot.model import RobotModel


def leg_clearances(
    robot: RobotModel,
    pose: Pose,
    b: Boundary,
    obstacle_box: Boundary,
    knee_shift: dict[str, np.ndarray] | None = None,
) -> dict[str, Any]:
    """Hits of the safety boundary per sample and the smallest distance to the obstacle.
    ``knee_shift`` (per side, (2, n) m): the legs' x-z outlines with the 3-D knees
    (:func:`planner.robot.collision.shift_knee`; the obstacle spans the path in y)."""
    out: dict[str, Any] = {"hits": np.zeros(pose.hip_x.shape, dtype=bool)}
    dmin = np.inf
    ob = obstacle_box
    for side, leg in (("left", pose.left), ("right", pose.right)):
        shift = None if knee_shift is None else knee_shift[side]
        s = leg_segments_xz(robot, pose.hip_x, pose.hip_z, leg, shift)
        out["hits"] |= segments_xz_hit_box(s, b)
        # The closest segment, in any order (the minimum is exact).
        p = np.stack((s[0].ravel(), s[1].ravel()), axis=-1)
        q = np.stack((s[2].ravel(), s[3].ravel()), axis=-1)
        dmin = min(dmin, min_segments_box_distance(p, q, ob.x0, ob.x1, ob.top))
    out["min_clearance"] = dmin
    return out


def swing_sole_apex(robot: RobotModel, m: Motion, b: Boundary) -> dict[str, float]:
    """Per leg, the highest point its sole reaches above the safety boundary's top (m)
    while it swings over the obstacle (a good motion lifts the feet no higher than it
    needs)."""
    out = {}
    for side in SIDES:
        f = m.foot(side)  # type: ignore[arg-type]
        over = (~f.support) & (f.x + robot.foot.toe > b.x0) & (f.x - robot.foot.heel < b.x1)
        if not over.any():
            continue
        low = sole_height(robot, f.x[over], f.z[over], f.pitch[over])
        out[side] = round(float(low.max()) - b.top, 6)
    return out


def swing_overshoot(m: Motion, b: Boundary) -> dict[str, dict[str, float]]:
    """Per leg, how far its ankle goes behind its lift-off and ahead of its landing (m)
    during the swing that crosses the obstacle: room the motion needs along the path
    besides the obstacle's (a foot swung 0.5 m past its landing and back is within every
    limit, but it sweeps what stands there)."""
    out = {}
    for side in SIDES:
        f = m.foot(side)  # type: ignore[arg-type]
        edges = np.flatnonzero(np.diff(np.concatenate([[0], (~f.support).astype(int), [0]])))
        for a, e in zip(edges[::2], edges[1::2], strict=True):
            x = f.x[max(a - 1, 0) : e + 1]  # from the last stance sample to the first
            if x[0] < b.x0 and x[-1] > b.x1:
                out[side] = {
                    "behind": round(max(0.0, float(x[0] - x.min())), 6),
                    "ahead": round(max(0.0, float(x.max() - x[-1])), 6),
                }
    return out
