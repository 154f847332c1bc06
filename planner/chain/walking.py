"""Ordinary walking through the two preview loops (paper §II-III; Kajita 2003, Fig. 2).

No obstacle: straight steps of a given length and time, the ZMP reference from the
footholds, ordinary swing feet, constant hip height. It demonstrates (and the tests
measure) that the second loop cancels most of the multibody ZMP error of the first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.chain.footholds import Gait, build_gait, sample_times, zmp_reference
from planner.chain.motion import Motion, TwoLoops, normal_swing_tracks, two_loops
from planner.chain.preview import preview_gains
from planner.problem import Side, StepTimes, other
from planner.robot.model import RobotModel


@dataclass(frozen=True)
class WalkResult:
    t: np.ndarray  # s
    gait: Gait
    zmp_ref: np.ndarray  # m
    loops: TwoLoops

    @property
    def max_error_first(self) -> float:  # m
        return float(np.max(np.abs(self.loops.mb_first.zmp - self.zmp_ref)))

    @property
    def max_error_final(self) -> float:  # m
        return float(np.max(np.abs(self.loops.mb_final.zmp - self.zmp_ref)))


def walk(
    robot: RobotModel,
    n_steps: int = 8,
    step_length: float = 0.2,
    times: StepTimes | None = None,
    T: float = 0.005,
    first: Side = "right",
    swing_height: float = 0.05,
    R: float = 1e-8,
) -> WalkResult:
    """Walk ``n_steps`` steps of ``step_length`` (foothold to foothold), then close the feet."""
    times = times or StepTimes()
    foot: Side = first
    holds = []
    for i in range(1, n_steps + 1):
        holds.append((foot, i * step_length, "approach"))
        foot = other(foot)
    holds.append((foot, n_steps * step_length, "closing"))
    offset = 0.5 * (robot.foot.toe - robot.foot.heel)
    gait = build_gait(holds, times, offset)  # type: ignore[arg-type]
    t = sample_times(gait.t_end, T)
    zref = zmp_reference(gait, t)
    tracks = normal_swing_tracks(robot, gait, t, swing_height)
    base = Motion(
        t=t,
        hip_x=np.zeros_like(t),
        hip_z=np.full(t.shape, robot.hip_height_nominal),
        trunk=np.zeros_like(t),
        left=tracks["left"],
        right=tracks["right"],
    )
    gains = preview_gains(robot.com_height_nominal(), T, R=R, NL=round(1.6 / T))
    return WalkResult(t, gait, zref, two_loops(robot, gains, zref, base))
