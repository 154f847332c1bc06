"""The frontal plane's cart-table (paper §II, eq. 1, its y–z half): the feet beside the
walking line, the lateral ZMP reference, and the lateral preview on the same gains.

Groundwork for issue 27 (the frontal plane), not yet in the plan document: the paper's
pattern generator is "two cart-table representations for the horizontal motion in the
sagittal (x–z) and the frontal (y–z) plane separately"; this module is the second one,
run on the sagittal gait's timing, so that what the lateral transfer needs can be measured
before the document, the checks and the second stage gain y (bench/lateral.py).

Conventions (contract, "The frontal plane"): y to the robot's left, the origin midway
between the ankles of the initial stance; the robot's lateral numbers are
:mod:`planner.robot.frontal`'s; each foot at ±``step_width``/2, its sole from
``inner`` (toward the walking line) to ``outer`` around the ankle. The lateral ZMP
reference follows jrl-walkgen's: at the stance sole's centre in single support, a linear
ramp to the next one's in double support, from and to midway between the feet standing.
With ``edge`` (m) the reference instead moves to the stance sole's inner edge (that far
inside it) over the ``edge_time`` (s) before each double support, crosses to the next
sole's inner edge during it, and reaches that sole's centre ``edge_time`` after it: the
jump across a short double support shrinks from the feet's distance to the gap between the
soles' inner edges (the lateral transfer moved into the neighbouring single supports,
issue 27 item 3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import minimum_filter1d

from planner.chain.footholds import Gait, support
from planner.chain.preview import PreviewGains, preview
from planner.problem import Side, other
from planner.robot.frontal import Frontal


def sole_y(side: Side, frontal: Frontal) -> tuple[float, float]:
    """The sole's lateral extent (lowest y, highest y), m, around the ankle's lateral place
    (:meth:`planner.robot.frontal.Frontal.foot_y`)."""
    y = frontal.foot_y(side)
    if side == "left":
        return y - frontal.inner, y + frontal.outer
    return y - frontal.outer, y + frontal.inner


# m: the swing sole passes the stance sole at least this far from it sideways
SWING_CLEARANCE = 0.01
MAX_INSET = 0.04  # m, the most a swing ankle moves toward the walking line


def swing_inset(frontal: Frontal) -> float:
    """How far (m) a swing ankle moves toward the walking line at mid-swing: as far as
    the soles' gap standing allows with SWING_CLEARANCE between them, at most MAX_INSET
    (HRP-2: the inner edges 5.2 cm apart, 4 cm)."""
    gap = frontal.foot_y("left") - frontal.inner - (frontal.foot_y("right") + frontal.inner)
    return max(0.0, min(MAX_INSET, gap - SWING_CLEARANCE))


APART_RAMP = 0.05  # m, of the feet's x distance over which a swing ankle may go under its hip
APART_SMOOTHING = 0.15  # s, half the time a swing ankle takes to move in or out


def apart(dx: np.ndarray, heel: float, toe: float, T: float) -> np.ndarray:
    """0 … 1 per sample (T s apart): how clear of each other in x two soles ``dx`` (m)
    apart are. 0 while their rectangles could overlap in plan view (within heel + toe +
    SWING_CLEARANCE), 1 from APART_RAMP farther. A swing foot passes the other one in tens
    of ms, so the measure is then held to its lowest over ± APART_SMOOTHING and smoothed
    over the same window (a Hann kernel): never above the unsmoothed one (the soles cannot
    overlap), and moving in or out over 0.3 s at least (9 cm in 50 ms had blown the legs'
    torques up to 1000 N m). Normal steps, beside the other foot for most of their swing,
    keep 0."""
    u = np.clip((np.abs(dx) - heel - toe - SWING_CLEARANCE) / APART_RAMP, 0.0, 1.0)
    r = max(1, round(APART_SMOOTHING / T))
    low = minimum_filter1d(u, 2 * r + 1, mode="nearest")
    w = np.hanning(2 * r + 3)[1:-1]
    padded = np.pad(low, r, mode="edge")
    return np.convolve(padded, w / w.sum(), mode="valid")


def ankle_y(
    frontal: Frontal,
    side: Side,
    on: np.ndarray,
    pelvis_y: np.ndarray | None = None,
    clear: np.ndarray | None = None,
) -> np.ndarray:
    """The ankle's lateral place (m) per sample, ``on`` its support flags: at its foot's
    place while on the floor; in each swing toward the walking line along 64 s³ (1 − s)³
    (s: the swing's share done; zero velocity and acceleration where it lifts and lands),
    by :func:`swing_inset` at mid-swing beside the other foot, and where the soles are clear
    of each other in x (``clear``: :func:`apart`) as far as under its own hip joint
    (``pelvis_y``: the pelvis's lateral place). With the pelvis over the stance foot the swing
    hip is 0.13-0.14 m inside its foothold; a swing leg that far from vertical in the frontal
    plane tilts its plane by atan(offset / height), which reaches 90° where the trailing leg
    folds its ankle up to the hip (the grid's 0.25 × 0.10 m: hip yaw to 43°, ankle roll to
    40°, the lateral multibody ZMP metres off)."""
    on = np.asarray(on, bool)
    y = np.full(on.shape, frontal.foot_y(side))
    inward = -1.0 if side == "left" else 1.0
    reach = np.full(on.shape, swing_inset(frontal))
    if pelvis_y is not None and clear is not None:
        under = inward * (pelvis_y + frontal.hip_y(side) - frontal.foot_y(side))
        reach = reach + (np.maximum(under, reach) - reach) * clear
    edges = np.flatnonzero(np.diff(np.concatenate([[1], on.astype(int), [1]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):  # each swing [a, b)
        s = (np.arange(a, b) - (a - 1)) / (b - a + 1)
        y[a:b] += inward * reach[a:b] * 64.0 * s**3 * (1.0 - s) ** 3
    return y


def _centre(side: Side, frontal: Frontal) -> float:
    lo, hi = sole_y(side, frontal)
    return 0.5 * (lo + hi)


def _inner(side: Side, frontal: Frontal, edge: float) -> float:
    """The point ``edge`` inside the sole from its inner edge."""
    lo, hi = sole_y(side, frontal)
    return lo + edge if side == "left" else hi - edge


def lateral_zmp_reference(
    gait: Gait,
    frontal: Frontal,
    t: np.ndarray,
    edge: float | None = None,
    edge_time: float = 0.2,
) -> np.ndarray:
    """The lateral ZMP reference y (m) at the sample times ``t`` (see the module
    docstring; ``edge``: the transfer between the soles' inner edges instead)."""
    knots_t = [0.0]
    knots_p = [0.0]
    for s in gait.steps:
        stance = other(s.foot)
        ds0, ds1 = s.t_lift - s.double, s.t_lift
        if edge is None or knots_t[-1] > ds0 - edge_time:
            knots_t += [ds0, ds1]
            knots_p += [knots_p[-1], _centre(stance, frontal)]
        else:
            # at the old stance sole's inner edge before the double support, at the new
            # one's inner edge after it, its centre edge_time later
            knots_t += [ds0 - edge_time, ds0, ds1, min(ds1 + edge_time, s.t_land)]
            knots_p += [
                knots_p[-1],
                _inner(s.foot, frontal, edge),
                _inner(stance, frontal, edge),
                _centre(stance, frontal),
            ]
        knots_t.append(s.t_land)
        knots_p.append(_centre(stance, frontal))
    last = gait.steps[-1].t_land if gait.steps else 0.0
    knots_t += [last + gait.end_double, max(gait.t_end, last + gait.end_double)]
    knots_p += [0.0, 0.0]
    return np.interp(t, np.asarray(knots_t), np.asarray(knots_p))


def lateral_support(gait: Gait, frontal: Frontal, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The support region's lateral extent [lo, hi] (m) per sample: the stance sole's in
    single support, both soles' together in double support (the soles side by side
    overlap in x, so their hull's lateral extent is the union of theirs)."""
    lo = np.full(t.shape, np.inf)
    hi = np.full(t.shape, -np.inf)
    for side in ("left", "right"):
        on = support(gait, side, t)
        a, b = sole_y(side, frontal)
        lo = np.where(on, np.minimum(lo, a), lo)
        hi = np.where(on, np.maximum(hi, b), hi)
    return lo, hi


@dataclass(frozen=True)
class LateralMotion:
    """The frontal cart-table's answer to a lateral reference."""

    zmp_ref: np.ndarray  # m, y
    cog: np.ndarray  # m, the CoG's lateral position
    zmp: np.ndarray  # m, the cart-table ZMP
    margin: np.ndarray  # m, the ZMP's distance inside the support region (negative: out)

    @property
    def max_error(self) -> float:  # m, the largest |zmp - zmp_ref|
        return float(np.abs(self.zmp - self.zmp_ref).max())

    @property
    def sway(self) -> float:  # m, the CoG's largest lateral excursion
        return float(np.abs(self.cog).max())


# m, added to the cart-table's hip-ankle offset: the second loop moves the pelvis up to
# about 1.5 cm beyond the cart-table's CoG (it carries the swing leg's mass; the paper's
# case: pelvis sway 10.4 cm, CoG 8.9 cm), which the chain cannot know before that loop
LOOP_ALLOWANCE = 0.015


def leg_offsets(
    gains: PreviewGains, gait: Gait, frontal: Frontal, t: np.ndarray
) -> dict[Side, np.ndarray]:
    """Each leg's lateral offset between hip joint and ankle (m, >= 0) per sample, as the
    chain can know it before the lateral loops: the pelvis at the cart-table's CoG (loop 1)
    and LOOP_ALLOWANCE more. The swayed leg's plane is tilted by it, so the leg reaches
    sqrt(reach² − offset²) in its sagittal projection (issue 27 item 4: the sagittal
    planning uses the 3-D leg length)."""
    pelvis = preview(gains, lateral_zmp_reference(gait, frontal, t)).x
    return {
        side: np.abs(ankle_y(frontal, side, support(gait, side, t)) - pelvis - frontal.hip_y(side))
        + LOOP_ALLOWANCE
        for side in ("left", "right")
    }


def lateral_motion(
    gains: PreviewGains,
    gait: Gait,
    frontal: Frontal,
    t: np.ndarray,
    edge: float | None = None,
    edge_time: float = 0.2,
) -> LateralMotion:
    """The lateral preview (the sagittal one's gains: the same CoG height and settings)
    on the lateral reference, and where its ZMP lies in the soles."""
    ref = lateral_zmp_reference(gait, frontal, t, edge, edge_time)
    res = preview(gains, ref)
    lo, hi = lateral_support(gait, frontal, t)
    margin = np.minimum(res.zmp - lo, hi - res.zmp)
    return LateralMotion(ref, res.x, res.zmp, margin)
