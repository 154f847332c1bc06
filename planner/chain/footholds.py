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

Side = Literal["left", "right"]
Kind = Literal["approach", "before", "first_over", "second_over", "after", "closing"]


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
