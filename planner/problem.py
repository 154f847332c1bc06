"""The planning problem as the core sees it: frozen dataclasses with units.

The request's pydantic model (``planner.schemas``) is converted into these in one place
(``planner.schemas.to_problem``); nothing below the boundary sees pydantic.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from planner.footholds import Side, StepTimes
from planner.robot import RobotModel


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
class Boundary:
    """The safety boundary o1..o4 (paper Fig. 4): the obstacle grown by the margins.

    o1 = (x0, 0) near foot, o2 = (x0, top) near top, o3 = (x1, top), o4 = (x1, 0)."""

    x0: float  # m, near face
    x1: float  # m, far face
    top: float  # m

    @staticmethod
    def around(ob: Obstacle, mg: Margin) -> Boundary:
        return Boundary(
            ob.distance - mg.horizontal,
            ob.distance + ob.width + mg.horizontal,
            ob.height + mg.vertical,
        )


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
    # planner.executable); "report": only the knee and ankle ranges are kept, the rest is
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
    # The request leaves the crossing steps' single-support time (gait.times.over_single)
    # unset: where no straddle at that default gives an executable plan, the second stage
    # may use planner.straddles.CROSSING_TIMES (the plan's step_over.over_single says which).
    timing_free: bool = False

    @property
    def boundary(self) -> Boundary:
        return Boundary.around(self.obstacle, self.margin)
