"""Footholds, step timing and the ZMP reference (paper §IV.A end, §IV.D, Fig. 3, Fig. 8).

A gait is a sequence of steps; each step is a double-support phase (the ZMP reference
moves linearly from the previous stance foot to the new one) followed by a single
support phase on the stance foot while the other foot swings. The ZMP reference sits
at the centre of the stance sole ((toe − heel)/2 in front of the ankle), which leaves
the same margin to heel and toe. The gait starts and ends standing on both feet side
by side, the ZMP between them.

Step-over footholds (the original 2006 scheme, see ``reference`` in the README):
approach steps of at most the nominal length, evened out so that the rear foot ends
exactly at ``rear_ankle_x`` from feasibility; then the step before (the hip rises),
the first leg over, an almost instantaneous double support straddling the obstacle,
the second leg over, the step after (the hip lowers) and a closing step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from planner.chain.feasibility import Feasibility
from planner.problem import Problem, Side, StepTimes, other

Kind = Literal["approach", "before", "first_over", "second_over", "after", "closing"]


@dataclass(frozen=True)
class Step:
    foot: Side  # the swinging foot
    x_from: float  # m, ankle x at lift-off
    x_to: float  # m, ankle x at touch-down
    t_lift: float  # s, lift-off (end of the double support before it)
    t_land: float  # s, touch-down
    double: float  # s, the double support that precedes the lift-off
    kind: Kind = "approach"
    roll: float = 0.0  # m, ZMP travel heel-to-toe over the stance sole during the swing


@dataclass(frozen=True)
class Gait:
    steps: tuple[Step, ...]
    t_end: float  # s, total duration
    x0_left: float  # m, initial ankle x
    x0_right: float  # m
    zmp_offset: float  # m, ZMP reference in front of the stance ankle
    end_double: float = 0.1  # s, the final transfer to both feet

    def final_x(self, side: Side) -> float:
        x = self.x0_left if side == "left" else self.x0_right
        for s in self.steps:
            if s.foot == side:
                x = s.x_to
        return x


def build_gait(
    footholds: list[tuple[Side, float, Kind]],
    times: StepTimes,
    zmp_offset: float,
    x0: float = 0.0,
    roll: float = 0.0,
) -> Gait:
    """Time the steps: each (foot, target ankle x, kind) becomes a step in order.

    ``roll`` (m) is the ZMP's heel-to-toe travel over the stance sole during the slow
    step-over steps: it spreads the CoG's advance over the long single supports instead
    of concentrating it around the short straddle (the cart-table's CoG otherwise waits
    over the stance foot and then runs)."""
    pos: dict[Side, float] = {"left": x0, "right": x0}
    t = times.start
    steps = []
    for foot, x_to, kind in footholds:
        slow = kind in ("before", "first_over", "second_over", "after")
        ds = times.over_double if slow else times.normal_double
        ss = times.over_single if slow else times.normal_single
        if kind == "approach" or kind == "closing":
            ds = times.normal_double
        t_lift = t + ds
        steps.append(
            Step(foot, pos[foot], x_to, t_lift, t_lift + ss, ds, kind, roll if slow else 0.0)
        )
        pos[foot] = x_to
        t = t_lift + ss
    end = times.normal_double
    return Gait(tuple(steps), t + end + times.end, x0, x0, zmp_offset, end)


def sample_times(t_end: float, T: float) -> np.ndarray:
    return np.arange(math.floor(t_end / T + 1e-9) + 1) * T


def zmp_reference(gait: Gait, t: np.ndarray) -> np.ndarray:
    """Piecewise-linear ZMP reference x (m) at the sample times ``t``: at the stance sole's
    centre (rolling ``Step.roll`` heel to toe) in single support, linear in between."""
    pos: dict[Side, float] = {"left": gait.x0_left, "right": gait.x0_right}
    off = gait.zmp_offset
    knots_t = [0.0]
    knots_p = [0.5 * (pos["left"] + pos["right"]) + off]
    for s in gait.steps:
        stance = pos[other(s.foot)] + off
        knots_t += [s.t_lift - s.double, s.t_lift, s.t_land]
        knots_p += [knots_p[-1], stance - 0.5 * s.roll, stance + 0.5 * s.roll]
        pos[s.foot] = s.x_to
    last = gait.steps[-1].t_land if gait.steps else 0.0
    end = 0.5 * (pos["left"] + pos["right"]) + off
    knots_t += [last + gait.end_double, gait.t_end]
    knots_p += [end, end]
    return np.interp(t, np.asarray(knots_t), np.asarray(knots_p))


def support(gait: Gait, side: Side, t: np.ndarray) -> np.ndarray:
    """True while the foot bears weight (it is not swinging)."""
    sup = np.ones(t.shape, dtype=bool)
    for s in gait.steps:
        if s.foot == side:
            sup &= ~((t > s.t_lift) & (t < s.t_land))
    return sup


def approach_footholds(
    first: Side, rear_x: float, nominal: float
) -> list[tuple[Side, float, Kind]]:
    """Steps from x = 0 to both feet reaching ``rear_x`` is the *first* leg's stance before
    the step before: the second (trailing) leg is the rear foot in the straddle.

    Steps alternate, none longer than ``nominal``, all of equal length."""
    n = max(1, math.ceil(rear_x / nominal - 1e-9)) if rear_x > 1e-9 else 0
    out: list[tuple[Side, float, Kind]] = []
    foot = first
    for i in range(1, n + 1):
        out.append((foot, rear_x * i / n, "approach"))
        foot = other(foot)
    return out


# Step-over footholds --------------------------------------------------------------------
def step_over_footholds(problem: Problem, f: Feasibility) -> list[tuple[Side, float, Kind]]:
    """Approach steps (at most nominal, evened out), then the step-over sequence."""
    first: Side = problem.first_leg
    second = other(first)
    s_n = problem.gait.nominal_step
    x_r, x_f = f.rear_ankle_x, f.front_ankle_x
    n = math.ceil(x_r / s_n - 1e-9) if x_r > 1e-3 else 0
    holds: list[tuple[Side, float, Kind]] = []
    foot = first if n % 2 == 1 else second  # the last approach step is the first leg's
    for k in range(1, n + 1):
        holds.append((foot, x_r * k / n, "approach"))
        foot = other(foot)
    holds += [
        (second, x_r, "before"),
        (first, x_f, "first_over"),
        (second, x_f, "second_over"),
        (first, x_f + s_n, "after"),
        (second, x_f + s_n, "closing"),
    ]
    return holds


def gait_for(problem: Problem, f: Feasibility) -> Gait:
    """Every step of the plan (approach, step-over sequence) with its times."""
    robot = problem.robot
    offset = 0.5 * (robot.foot.toe - robot.foot.heel)
    holds = step_over_footholds(problem, f)
    return build_gait(holds, problem.gait.times, offset, roll=problem.gait.zmp_roll)
