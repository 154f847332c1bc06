"""The planning problem as the core sees it: frozen dataclasses with units.

The request's pydantic model (``planner.answer.schemas``) is converted into these in one place
(``planner.answer.schemas.to_problem``); nothing below the boundary sees pydantic.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from planner.robot.collision import Boundary
from planner.robot.model import RobotModel

Side = Literal["left", "right"]


def other(side: Side) -> Side:
    return "right" if side == "left" else "left"


@dataclass(frozen=True)
class StepTimes:
    """Durations of the phases (s).

    Step-over steps are the original implementation's (2006: 1.5 s single, 0.04 s
    double support). Normal steps keep its 0.8 s period but with 0.1 s of double
    support instead of 0.02 s: a 0.2 m ZMP transfer in 4 samples is not trackable by the
    cart-table to better than about 5 mm, which would dominate the ZMP error. The robot
    stands 2 s first because the two loops together look 2 NL samples ahead (paper §III):
    the second loop's ΔZMP is only constant over its first horizon if the first loop's
    motion starts after it."""

    normal_single: float = 0.7
    normal_double: float = 0.1
    over_single: float = 2.0  # the step before, both crossing steps, the step after
    over_double: float = 0.04  # the double supports around and between crossing steps
    start: float = 2.0  # standing still before the first step
    end: float = 1.5  # standing still after the last step (lets the preview settle)


# s: the crossing steps' single-support times (StepTimes.over_single: the step before,
# both crossing steps and the step after) tried, on the request's straddle, after every
# straddle at the request's own timing, where the request leaves that time unset. On
# Talos' grid (3 cm margins), 0.20 x 0.20 and 0.30 x 0.10 m are refused at 2.0 s (an
# ankle out of reach, at the deadline) and executable at 1.2 s from the low swings (12
# and 31 iterations, 3 s once its solver is built); 1.5 s rescued only the second, 2.5
# s neither, 3.0 s the second. HRP-2's one refusal by the second stage (0.30 x 0.10 m)
# stays refused at 1.2, 1.5, 2.5 and 3.0 s (docs/decisions.md). Each time has an NLP of
# its own (its phase structure), assembled in about 0.2 s from the shared compiled node
# functions (planner.optimisation.kernels); planner.api.warmup assembles both.
CROSSING_TIMES = (1.2,)


@dataclass(frozen=True)
class Obstacle:
    height: float  # m, O_h
    width: float  # m, O_w, extent along the walking direction
    distance: float  # m, from x = 0 to the near face


@dataclass(frozen=True)
class Margin:
    horizontal: float  # m, S_w, on both vertical faces
    vertical: float  # m, S_h, on top


@dataclass(frozen=True)
class GaitOptions:
    nominal_step: float = 0.20  # m, the original's normal step length
    swing_height: float = 0.05  # m, apex of a normal swing above the floor
    apex_clearance: float = 0.04  # m, leading ankle apex above the safety boundary (2006)
    hip_tolerance: float = 0.02  # m, double-support hip x uncertainty the straddle must tolerate
    # rad, knee bend the straddle keeps (>= the robot's q_min): the leading foot lands
    # while the hip is still behind and the trailing foot leaves while the hip runs on,
    # which needs reach in hand (the pipeline also tries 25 deg before refusing).
    straddle_knee_min: float = 0.7854
    straddle_margin: float = 0.01  # m, thighs and shanks from the boundary in the straddle
    zmp_roll: float = 0.16  # m, heel-to-toe ZMP travel in the step-over single supports
    times: StepTimes = field(default_factory=StepTimes)


@dataclass(frozen=True)
class PreviewOptions:
    """Preview servo weights (Kajita 2003). R is 100x smaller than the reference gains'
    1e-6: it lets the cart-table follow the almost instantaneous straddle transfer to
    about 5 mm instead of 36 mm, with the same peak CoG acceleration (measured)."""

    Qe: float = 1.0
    R: float = 1e-8
    horizon: float = 1.6  # s, NL = horizon / sample_time


@dataclass(frozen=True)
class RefineOptions:
    enabled: bool = False
    max_wall_time: float = 5.0  # s


@dataclass(frozen=True)
class Problem:
    obstacle: Obstacle
    margin: Margin
    robot: RobotModel
    first_leg: Side = "right"
    sample_time: float = 0.005  # s
    gait: GaitOptions = field(default_factory=GaitOptions)
    preview: PreviewOptions = field(default_factory=PreviewOptions)
    refine: RefineOptions = field(default_factory=RefineOptions)
    # "enforce": every returned plan keeps every joint range, speed and torque limit the
    # robot gives (a chain plan that does not is made executable by the second stage,
    # planner.optimisation); "report": only the knee and ankle ranges are kept, the rest is
    # measured and reported (research use: the paper's chain alone).
    limits: str = "enforce"
    # Where the second stage starts the crossing swings: "auto" (the low swings first,
    # every solve stopped once it meets its rows), "low" (the same, the low swings' solves
    # run until their cost settles) or "chain" (the chain's motion first, the low swings
    # first where it overstretches a leg or has no P1/P2; planner.pipeline).
    swings: str = "auto"
    # The first stage (the chain) holds the hip to its range while it plans (P1/P2 and
    # the adapter's hip events): the request's legacy enforce_hip_range.
    enforce_hip_range: bool = False
    # "3d": the plan has its lateral motion and its checks (planner.checks.frontal);
    # "sagittal": the paper's plane alone (research; a robot without lateral numbers)
    plane: str = "sagittal"
    # The request leaves the crossing steps' single-support time (gait.times.over_single)
    # unset: where no straddle at that default gives an executable plan, the second stage
    # may use planner.problem.CROSSING_TIMES (the plan's step_over.over_single says which).
    timing_free: bool = False
    # The second stage may start from the robot's atlas of solved problems (planner.memory;
    # planner.pipeline.warm) where it has one that serves this problem.
    atlas: bool = True

    @property
    def boundary(self) -> Boundary:
        return boundary_around(self.obstacle, self.margin)


def boundary_around(ob: Obstacle, mg: Margin) -> Boundary:
    """The safety boundary o1..o4 (paper Fig. 4): the obstacle grown by the margins."""
    return Boundary(
        ob.distance - mg.horizontal,
        ob.distance + ob.width + mg.horizontal,
        ob.height + mg.vertical,
    )
