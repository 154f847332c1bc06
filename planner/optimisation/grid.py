"""The executable-motion problem's options, correction spline and nodes.

Window: :func:`planner.optimisation.window.window_for` — the step before the obstacle, both
crossing steps and the step after, with the three short double supports between them
(phases 0..6). Outside it the chain's plan is kept.

Correction: a quartic B-spline per coordinate (C³: a breakpoint does not kick the
second-difference ZMP), ``intervals_crossing`` intervals per crossing single support and
``intervals_outer`` per outer one, one per double support. Its DEGREE outermost control
points are 0, so the motion joins the chain's plan up to the jerk at both ends; an
ankle's control points are free only where their whole support lies in that leg's swing
over the obstacle (a crossing step, :data:`CROSSING`), so a stance foot stays exactly on
its foothold, flat, and a swing lands where the chain lands it. The swings of the steps
before and after are the chain's: free, Ipopt used them as counterweights and an
ordinary 0.19 m step swung its ankle 0.52 m back and up to 0.56 m (docs/decisions.md).

Nodes: 5 ms samples of the window with rows. Limit nodes (ZMP, joint ranges, speeds,
torques, reach; the floor where a leg swings) every ``zmp_spacing`` in single support and
every sample within ``ds_near`` of a double support, where the ZMP crosses between the
feet; clearance nodes every ``clear_spacing`` over the whole window (a leg lifting off
beside the boundary in the step after came within it when they stopped earlier).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline

from planner.optimisation.window import Window, swinging

DEGREE = 4
TOL = 1e-9  # s, time comparisons
CROSSING = (2, 4)  # the window's phases that step over the obstacle (see the docstring)


@dataclass(frozen=True)
class ExecOptions:
    """Discretisation, margins and weights of the executable-motion problem."""

    intervals_crossing: int = 14  # spline intervals per crossing single support
    intervals_outer: int = 6  # ... per single support of the steps before and after
    zmp_spacing: float = 0.04  # s, between limit nodes in single support
    ds_near: float = 0.03  # s, every sample this close to a double support is a node
    clear_spacing: float = 0.02  # s, between clearance nodes
    zmp_margin: float = 0.012  # m, ZMP kept this far inside the support region at nodes
    clearance: float = 0.004  # m, outline points kept this far outside the boundary
    range_margin: float = math.radians(0.5)  # rad, inside each joint range at nodes
    limit_share: float = 0.92  # of the speed and torque limits, at nodes
    floor: float = 0.0005  # m, swing soles above the floor at nodes
    # Cost weights. No joint-acceleration term: second differences over 5 ms put 1e9
    # into the Hessian and Ipopt's line search stalled (100+ iterations against 29).
    w_speed: float = 1e-2  # cost: joint speeds² (rad²/s²) per second
    w_lift: float = 2.0  # cost: ankle heights above rest² (m²) per second
    w_pull: float = 1.0  # cost: correction control points² (m², rad²)
    smooth: float = 0.02  # s, Gaussian filter of the chain's swings before (see solve)
    rounds: int = 6  # solves at most (bounds tightened, separating lines re-chosen between)
    max_iter: int = 200  # Ipopt iterations per solve
    max_iterations: int = 300  # over all rounds: no new round past it
    # s per solve (Ipopt stops; the checks then decide): a safety net under the caller's
    # deadline, which stops a solve through the iteration callback (min_solve_time). Not
    # lower: 0.25 x 0.10 m's kinematic solve takes 103 iterations (10.3 s on an idle
    # build machine), and 12 s cut it on a loaded one, which refused the obstacle.
    max_wall_time: float = 25.0
    # s: a solve starts only with this much left before the caller's deadline, and
    # stops there (Ipopt's iteration callback, planner.optimisation.nlp.Deadline)
    min_solve_time: float = 2.0
    kinematic_first: bool = True  # see planner.optimisation.solve.make_executable


@dataclass(frozen=True)
class Spline:
    knots: np.ndarray  # s, extended knot vector (local time)
    n_ctrl: int

    def basis(self, t: np.ndarray) -> np.ndarray:
        """B with B @ c = the correction at local times t (0 outside the window)."""
        t = np.asarray(t, dtype=float)
        lo, hi = self.knots[DEGREE], self.knots[-DEGREE - 1]
        spl = BSpline(self.knots, np.eye(self.n_ctrl), DEGREE, extrapolate=False)
        out = np.nan_to_num(spl(np.clip(t, lo, hi - 1e-12)))
        out[(t < lo - 1e-12) | (t > hi + 1e-12)] = 0.0
        return out


def spline_for(window: Window, opts: ExecOptions) -> Spline:
    breaks = [0.0]
    for i, p in enumerate(window.phases):
        crossing = p.swing is not None and i in CROSSING
        n = (
            1
            if p.swing is None
            else (opts.intervals_crossing if crossing else opts.intervals_outer)
        )
        breaks += list(p.start + (p.end - p.start) * np.arange(1, n + 1) / n)
    b = np.asarray(breaks)
    h0, h1 = b[1] - b[0], b[-1] - b[-2]
    knots = np.concatenate(
        [b[0] - h0 * np.arange(DEGREE, 0, -1), b, b[-1] + h1 * np.arange(1, DEGREE + 1)]
    )
    return Spline(knots, b.size + DEGREE - 1)


def free_points(window: Window, spl: Spline) -> list[np.ndarray]:
    """Per coordinate, the control points that may move (see the module docstring)."""
    n = spl.n_ctrl
    j = np.arange(n)
    inner = j[DEGREE:-DEGREE]
    a, b = spl.knots[j], spl.knots[j + DEGREE + 1]
    out = [inner, inner, inner]
    for leg in (0, 1):
        ok = np.zeros(n, dtype=bool)
        for i, p in enumerate(window.phases):
            if p.swing == leg and i in CROSSING:
                ok |= (a >= p.start - TOL) & (b <= p.end + TOL)
        out += [inner[ok[inner]]] * 3
    return out


@dataclass(frozen=True)
class Nodes:
    limit: np.ndarray  # int, window samples with limit rows
    clear: np.ndarray  # int, window samples with clearance rows
    floor: np.ndarray  # int, the limit nodes where a leg swings (floor rows)


def nodes_for(window: Window, T: float, opts: ExecOptions) -> Nodes:
    n = round(window.duration / T) + 1
    t = np.arange(n) * T
    k = np.arange(n)
    near = np.zeros(n, dtype=bool)
    for p in window.phases:
        if p.swing is None:
            near |= (t > p.start - opts.ds_near - TOL) & (t < p.end + opts.ds_near + TOL)
    lim = near | (k % max(1, round(opts.zmp_spacing / T)) == 0)
    lim[:2] = lim[-2:] = False  # joined to the chain's plan there
    clear = (k % max(1, round(opts.clear_spacing / T)) == 0) & (k > 0) & (k < n - 1)
    limit = np.flatnonzero(lim)
    sw = swinging(window, 0, limit * T) | swinging(window, 1, limit * T)
    return Nodes(limit, np.flatnonzero(clear), limit[sw])
