"""The support region under the feet (paper §III: the ZMP must stay inside it).

Sagittal: per sample the interval of x the stance sole covers, or both soles' hull in
double support; the checks keep the multibody ZMP inside it with a margin.
"""

from __future__ import annotations

import numpy as np

from planner.chain.motion import Motion
from planner.robot.model import RobotModel

SIDES = ("left", "right")


def support_interval(robot: RobotModel, m: Motion) -> tuple[np.ndarray, np.ndarray]:
    """Support region [lo, hi] (m) per sample: the stance sole or both soles' hull."""
    heel, toe = robot.foot.heel, robot.foot.toe
    lo = np.full(m.t.shape, np.inf)
    hi = np.full(m.t.shape, -np.inf)
    for f in (m.left, m.right):
        lo = np.where(f.support, np.minimum(lo, f.x - heel), lo)
        hi = np.where(f.support, np.maximum(hi, f.x + toe), hi)
    return lo, hi
