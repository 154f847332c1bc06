"""A request for the executable-motion problem: its parameters, the solves, the motion.

Parameters (:func:`make_executable`): the chain's coordinates at the samples the rows
read; per limit node the support region (the stance sole, or both soles' hull) and each
leg's share of the ground reaction; per clearance node and leg part a separating line of
the safety boundary and the part's outline points nearest it. A line is the supporting
line through the boundary's nearer top corner whose normal leaves the part farthest
away (:func:`separating_lines`, eq. 3's boundary o1..o4 of the paper): for a convex part
its signed distance to the boundary. The lines come from the current motion.

Rounds: after a solve, :class:`_Watch` evaluates the limit rows at every sample of the
window (the checks' own bounds), the floor under each swinging sole and the legs against
the boundary; where one breaks between nodes, the nodes on either side get a tighter
bound (the excess and a step), the lines are chosen again from the new motion, and the
problem is solved again from it. Rounds end when nothing breaks, or at the limits of
:class:`~planner.optimisation.grid.ExecOptions` (solves, iterations) or the caller's
deadline.

Rows that nothing can satisfy — a stance foot resting next to the boundary closer than
the clearance margin, a sole just lifting off below the floor margin — ask only not to
get worse there (their lower bounds per request).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d

from planner.chain.footholds import Gait
from planner.chain.motion import FootTrack, Motion, legs
from planner.chain.points import rest_to_rest
from planner.chain.preview import gains_for
from planner.checks.clearance import leg_clearances
from planner.checks.support import support_interval
from planner.checks.verify import FLOOR_TOL
from planner.optimisation.grid import ExecOptions
from planner.optimisation.nlp import (
    MET_FLOOR,
    Formulation,
    formulation_for,
    limit_bounds,
    swing_mask,
)
from planner.optimisation.rows import N_POINTS, PARTS, POINTS_PER_PART, pose_of
from planner.optimisation.window import WindowOptions, window_for
from planner.problem import Problem, Side, other
from planner.robot.collision import Boundary, knee_share
from planner.robot.dynamics import support_weight_terms
from planner.robot.kinematics import KinematicsError, joints_from_angles, link_states
from planner.robot.limits import sole_height
from planner.robot.model import RobotModel


@dataclass(frozen=True)
class Outcome:
    """The second stage's result: the motion (None when Ipopt gave nothing usable)."""

    motion: Motion | None
    status: (
        str  # solved, max_iter, max_time, stalled, infeasible, failed (the last solve), out_of_time
    )
    iterations: int  # over every solve
    solve_time: float  # s, over every solve
    build_time: float  # s, 0 when the solver was already built
    rounds: int  # solves
    violations: dict[str, float]  # largest row violation per kind, last solve
    size: tuple[int, int]  # variables, constraints
    kinematic_first: bool = False  # the first solve left out the ZMP and torque rows
    # The last round's motion whose solve met every row at the nodes, where the last
    # solve did not (it diverged, or ran out of time): checked after ``motion``.
    fallback: Motion | None = None
    # The last solve's decision vector and multipliers (rows, bounds): what an atlas of
    # solved problems stores as a warm start (planner.memory); None without a solve.
    solution: Solution | None = None


@dataclass(frozen=True)
class Solution:
    """A solve's decision vector (the correction's control points, then their lifted
    copies) and its multipliers: a start for another solve of the same formulation."""

    # (n_x,) m, rad: the correction spline's free control points on the start, then their
    # lifted copies (Formulation.lift; a start may give the control points alone, n_c)
    x: np.ndarray
    lam_g: np.ndarray  # (n_g,) the rows' multipliers (none: x alone starts a cold solve)
    lam_x: np.ndarray  # (n_x,) the bounds' multipliers (none: 0)


@dataclass(frozen=True)
class LateralParts:
    """What the 3-D motion adds to the second stage's sagittal limit rows, per sample."""

    reach: np.ndarray  # (n, 2) m², legs as first / second: squared lateral hip-ankle offset
    pitch: np.ndarray  # (n, 6) rad: 3-D minus sagittal hip, knee, ankle pitch (first, second)
    # (n, 2, 2) m, legs as first / second: the 3-D knee's x, z less the sagittal one's
    # (planner.checks.frontal.knee_shifts); None in the sagittal plane alone
    knee: np.ndarray | None = None


def lateral_parts(problem: Problem, gait: Gait, motion: Motion) -> LateralParts:
    """Each leg's squared lateral offset between hip joint and ankle in the 3-D motion the
    checks will build (planner.checks.frontal), the part of the leg's 3-D length its
    sagittal distance does not see; and how far the 3-D legs' pitch joints (the published
    ones, which the checks hold to the ranges) are from the sagittal ones (up to 0.5°: the
    tilted leg's plane, and the hip yaw a pitched trunk needs). 0 in the sagittal plane
    alone; and where the 3-D knees are against the sagittal ones (the legs' clearance).
    The pelvis: the lateral loops' on ``motion``
    (:func:`planner.chain.lateral_loops.lateral_loops`), its second loop's change from the
    cart-table's held to LATERAL_LOOP_CAP for the reach (a start whose legs overstretch
    has a multibody ZMP that says little); the optimised motion's differs by a few mm
    (LATERAL_REACH_MARGIN)."""
    n = motion.t.size
    robot = problem.robot
    if problem.plane != "3d" or robot.frontal is None:
        return LateralParts(np.zeros((n, 2)), np.zeros((n, 6)))
    from planner.chain.lateral_loops import lateral_loops, motion_ankle_y
    from planner.checks.frontal import knee_shifts

    f = robot.frontal
    loops = lateral_loops(robot, f, gains_for(problem), gait, motion)
    change = np.clip(loops.pelvis - loops.pelvis_first, -LATERAL_LOOP_CAP, LATERAL_LOOP_CAP)
    pelvis = loops.pelvis_first + change
    reach, pitch, knee = np.empty((n, 2)), np.empty((n, 6)), np.empty((n, 2, 2))
    pose = legs(robot, motion, clip=True)
    shifts = knee_shifts(robot, pose, {s: loops.bodies[s].knee for s in ("left", "right")})
    for leg, side in ((0, problem.first_leg), (1, other(problem.first_leg))):
        hip = pelvis + f.hip_y(side)
        y = motion_ankle_y(robot, f, motion, side, pelvis)
        dy = np.abs(y - hip) + LATERAL_REACH_MARGIN
        reach[:, leg] = dy * dy
        planar = joints_from_angles(motion.trunk, getattr(pose, side))
        q = loops.legs.joints[side]
        for j, (q3, q2) in enumerate(
            ((q.hip_pitch, planar.hip), (q.knee, planar.knee), (q.ankle_pitch, planar.ankle))
        ):
            pitch[:, 3 * leg + j] = q3 - q2
        knee[:, leg] = shifts[side].T
    return LateralParts(reach, pitch, knee)


def coordinates(m: Motion, first: Side) -> np.ndarray:
    """(n, 9) the nine coordinates of a motion, legs as first / second."""
    a, b = m.foot(first), m.foot(other(first))
    return np.stack([m.hip_x, m.hip_z, m.trunk, a.x, a.z, a.pitch, b.x, b.z, b.pitch], axis=1)


def with_coordinates(m: Motion, first: Side, k0: int, y: np.ndarray) -> Motion:
    """The motion with samples k0 .. k0 + len(y) replaced by the coordinates y."""
    sl = slice(k0, k0 + y.shape[0])

    def put(a: np.ndarray, col: int) -> np.ndarray:
        out = a.copy()
        out[sl] = y[:, col]
        return out

    tracks = {}
    for leg, side in ((0, first), (1, other(first))):
        f = m.foot(side)
        c = 3 + 3 * leg
        tracks[side] = replace(f, x=put(f.x, c), z=put(f.z, c + 1), pitch=put(f.pitch, c + 2))
    return replace(
        m,
        hip_x=put(m.hip_x, 0),
        hip_z=put(m.hip_z, 1),
        trunk=put(m.trunk, 2),
        left=tracks["left"],
        right=tracks["right"],
    )


def separating_lines(
    robot: RobotModel, y: np.ndarray, b: Boundary
) -> tuple[np.ndarray, np.ndarray]:
    """Per clearance node (rows of y): the clearance block's parameters (5 N_POINTS,
    n: per point the line n_x, n_z, offset and the point's local x, z) and each point's
    distance to its line (N_POINTS, n; see the module docstring)."""
    n = y.shape[0]
    theta = np.linspace(0.0, np.pi, 73)
    nx, nz = np.cos(theta), np.sin(theta)
    off = nx * np.where(theta <= np.pi / 2, b.x1, b.x0) + nz * b.top
    par = np.zeros((N_POINTS, 5, n))
    dist = np.zeros((N_POINTS, n))
    ls = link_states(robot, pose_of(robot, y.T, clip=True))
    col = 0
    for leg in (0, 1):
        for part, m in zip(PARTS, POINTS_PER_PART, strict=True):
            link = ls[1 + 3 * leg + PARTS.index(part)]
            local = np.asarray(getattr(robot.outlines, part), dtype=float)
            px, pz = link.point(local[:, 0][:, None], local[:, 1][:, None])  # (pts, n)
            d = px[:, :, None] * nx + pz[:, :, None] * nz - off  # (pts, n, angle)
            best = np.argmax(d.min(axis=0), axis=1)
            dd = d[:, np.arange(n), best]  # (pts, n)
            order = np.argsort(dd, axis=0)[:m]
            for j in range(m):
                par[col, :3] = np.stack([nx[best], nz[best], off[best]])
                par[col, 3:] = local[order[j]].T
                dist[col] = np.take_along_axis(dd, order[j][None, :], axis=0)[0]
                col += 1
    return par.reshape(5 * N_POINTS, n), dist


def reaction_shares(m: Motion, first: Side, k: np.ndarray) -> np.ndarray:
    """(4, len(k)) each leg's share of the ground reaction a + b p at plan samples k, legs
    as first / second: the rule of the plan's own torques
    (:func:`planner.robot.dynamics.support_weight_terms`, before its clipping)."""
    a, b = m.foot(first), m.foot(other(first))
    return np.stack(support_weight_terms(a.x[k], b.x[k], a.support[k], b.support[k]))


def _floor_bounds(form: Formulation, y: np.ndarray, robot: RobotModel) -> np.ndarray:
    """Lower bounds of the floor rows: the margin for a swinging sole (or what it has now,
    if less: just lifted off), none for a standing one."""
    kf = form.nodes.floor
    sw = swing_mask(form, kf)  # (2, n)
    out = np.empty((kf.size, 4))
    for leg in (0, 1):
        az, pitch = y[:, 4 + 3 * leg], y[:, 5 + 3 * leg]
        for c, px in enumerate((-robot.foot.heel, robot.foot.toe)):
            sole = az + np.sin(pitch) * px - np.cos(pitch) * robot.ankle_height
            bound = np.minimum(form.opts.floor, sole - 1e-6)
            out[:, 2 * leg + c] = np.where(sw[leg], bound, -1.0)
    return out.reshape(-1)


log = logging.getLogger(__name__)
# A solve whose rows (at its nodes, its own bounds) are all met within this (m, rad, share
# of a limit): above it the problem itself was not met.
ROW_TOL = 1e-4
# ... a warm start's (make_executable's ``warm``): rad, m, m², share of a limit, each far
# inside the rows' own margins (0.5 deg, 12 mm of ZMP, 4 mm of clearance, 8 % of a limit)
WARM_ROW_TOL = 5e-4
# ... and the violation past which one is not solved at all: on the 7 x 5 grid the starts
# that came back broke their rows by at most 0.12 (rad of a joint range), one that did not
# by 0.5 m of ZMP and 3.7x a torque limit (0.10 x 0.20 m, 14 iterations to fail, 5 s in
# all against the planner's own 3.2 s)
WARM_GIVE_UP = 0.3
# The limit rows left out of a first, kinematic solve (see make_executable).
RELAXED = ("zmp", "joint torque")

# How much a row's bound is tightened at the nodes on either side of a sample (between
# nodes) where the plan breaks the true limit, beyond the excess itself: per row kind.
BUMPS = {
    "zmp": 0.004,  # m
    "joint range": math.radians(0.5),
    "joint speed": 0.03,  # of the limit
    "joint torque": 0.03,
    "reach": 1e-4,  # m²
}
# m: added to each leg's lateral offset in lateral_parts (the optimised motion's second
# loop moves the pelvis by a few mm from the start's)
LATERAL_REACH_MARGIN = 0.005
# m: the most lateral_parts lets the second loop move the pelvis from the cart-table's
# (1.4 cm on the paper's case and the grid's plans)
LATERAL_LOOP_CAP = 0.03
CROSS_CAP = 0.45  # of a limit row's width: the most its bound is tightened (see tighten)
FLOOR_BUMP = 0.0005  # m
CLEAR_BUMP = 0.003  # m


def _neighbours(nodes: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Indices into the sorted ``nodes`` of the nodes just before and after samples k."""
    if k.size == 0 or nodes.size == 0:
        return np.zeros(0, dtype=int)
    j = np.searchsorted(nodes, k)
    return np.unique(np.clip(np.concatenate([j - 1, j]), 0, nodes.size - 1))


@dataclass
class _Watch:
    """The limit rows evaluated at every sample of the window, not only at nodes, against
    the checks' own bounds: where the motion breaks one between nodes, the nodes on
    either side get a tighter bound for the next round (by the excess and a bump)."""

    form: Formulation
    robot: RobotModel
    r: np.ndarray  # the robot's numbers (Formulation.numbers)
    samples: np.ndarray  # window samples with limit rows possible (all but the ends)
    p: np.ndarray  # (6, len(samples)): the limit block's parameters there
    true_lo: np.ndarray  # (rows,) the checks' bounds
    true_hi: np.ndarray
    swing: np.ndarray  # (2, len(samples)) bool: the legs that swing there
    lo_extra: np.ndarray  # (rows, limit nodes) m, rad, share: added to the lower bounds
    hi_extra: np.ndarray  # ... taken from the upper bounds
    floor_extra: np.ndarray  # (floor nodes,) m
    clear_extra: np.ndarray  # (clearance nodes,) m
    # (rows, len(samples)) what the 3-D motion adds to each row (LateralParts; 0 in the
    # sagittal plane alone, and for the speed and torque rows): the reach rows' squared
    # lateral offset (m²: the row is the sagittal distance², so the leg reaches in 3-D when
    # it plus this stays under the bound, issue 27 item 4), the range rows' 3-D minus
    # sagittal pitch (rad: the checks hold the 3-D angles to the ranges)
    lateral: np.ndarray
    parts: LateralParts | None = None  # the 3-D parts the rows were given (refresh)

    @classmethod
    def of(
        cls, form: Formulation, problem: Problem, motion: Motion, k0: int, parts: LateralParts
    ) -> _Watch:
        robot, first = problem.robot, problem.first_leg
        n_win = round(form.window.duration / form.T) + 1
        ks = np.arange(2, n_win - 2)
        lo, hi = support_interval(robot, motion)
        labels = form.block("limit").labels
        p = np.vstack([reaction_shares(motion, first, k0 + ks), lo[k0 + ks], hi[k0 + ks]])
        exact = replace(form.opts, range_margin=0.0, limit_share=1.0)
        t_lo, t_hi = limit_bounds(robot, exact, labels)
        shape = (len(labels), form.nodes.limit.size)
        return cls(
            form,
            robot,
            form.numbers(robot),
            ks,
            p,
            t_lo,
            t_hi,
            swing_mask(form, ks),
            np.zeros(shape),
            np.zeros(shape),
            np.zeros(form.nodes.floor.size),
            np.zeros(form.nodes.clear.size),
            _lateral_rows(labels, parts, k0 + ks),
            parts,
        )

    def refresh(self, parts: LateralParts, k0: int) -> None:
        """The 3-D parts again, on the latest round's motion: the optimised legs' 3-D pitch
        differs from the start's by more than the start's difference from the sagittal
        (0.30 x 0.02 m: the hip 0.2-0.9 deg past its range in 3-D with the start's)."""
        self.lateral = _lateral_rows(self.form.block("limit").labels, parts, k0 + self.samples)
        self.parts = parts

    def clear_3d(self, par: np.ndarray, k0: int) -> np.ndarray:
        """The clearance rows' extra lower bounds, node-major, that keep the 3-D legs' x-z
        outlines (planner.robot.collision.shift_knee) as far from their separating lines
        as the sagittal ones must be: each thigh or shank point moves with the 3-D knee by
        its share of the link; a row whose point moves toward the boundary gets that much
        more (never less: both the sagittal and the 3-D legs are checked)."""
        kc = self.form.nodes.clear
        if self.parts is None or self.parts.knee is None:
            return np.zeros(N_POINTS * kc.size)
        pr = par.reshape(N_POINTS, 5, kc.size)
        shift = self.parts.knee[k0 + kc]  # (nodes, 2 legs, 2)
        out = np.zeros((N_POINTS, kc.size))
        col = 0
        for leg in (0, 1):
            for part, m in zip(PARTS, POINTS_PER_PART, strict=True):
                for _ in range(m):
                    w = knee_share(self.robot, PARTS.index(part), pr[col, 4])
                    toward = pr[col, 0] * shift[:, leg, 0] + pr[col, 1] * shift[:, leg, 1]
                    out[col] = np.maximum(-w * toward, 0.0)
                    col += 1
        return out.reshape(-1, order="F")

    def lateral_at_nodes(self) -> np.ndarray:
        """(rows, limit nodes) the lateral part at the limit block's nodes."""
        return self.lateral[:, self.form.nodes.limit - self.samples[0]]

    def clear_rows(self) -> np.ndarray:
        """The clearance rows' extra margins, node-major: a swinging leg's, and a standing
        leg's thigh and shank (the hip moves them), not a standing foot's (it cannot move
        away from the boundary: extras there made the problem infeasible)."""
        sw = swing_mask(self.form, self.form.nodes.clear)  # (2, nodes)
        # per leg: the thigh's and the shank's points, then the foot's
        n_leg = POINTS_PER_PART[0] + POINTS_PER_PART[1]
        is_leg = np.arange(N_POINTS // 2) < n_leg
        rows = (sw.T[:, :, None] | is_leg[None, None, :]).reshape(sw.shape[1], -1)
        return (rows * self.clear_extra[:, None]).reshape(-1)

    def excess(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows, samples) how far the window's motion y is below / above the checks'
        bounds of each limit row at every sample (negative: inside), in the sagittal plane
        and in 3-D."""
        ks, blk = self.samples, self.form.block("limit")
        z = np.hstack([y[ks - 1], y[ks], y[ks + 1]]).T
        fun = blk.fun.map(ks.size, [False, False, True], [False, True])
        rows = np.asarray(fun(z, self.p, self.r)[0])
        # the sagittal and the 3-D values both (the checks hold both)
        low, high = rows + np.minimum(self.lateral, 0.0), rows + np.maximum(self.lateral, 0.0)
        return self.true_lo[:, None] - low, high - self.true_hi[:, None]

    def tighten(self, y: np.ndarray) -> bool:
        """True when the window's motion y keeps every limit row and the floor at every
        sample; else the bounds around each breach are tightened."""
        ks, blk = self.samples, self.form.block("limit")
        under, over = self.excess(y)
        ok = True
        kl = self.form.nodes.limit
        spacing = np.diff(kl).max(initial=1)  # a breach tightens the nodes this close
        lo, hi = limit_bounds(self.robot, self.form.opts, blk.labels)
        # A bound is never moved past CROSS_CAP of its row's width: a joint speed 2.2x its
        # limit between nodes (0.15 x 0.10 m on a shorter straddle) tightened its upper
        # bound below the lower one, and Ipopt refused the ill-posed problem (an error).
        cap = CROSS_CAP * (hi - lo)
        for j, name in enumerate(blk.labels):
            for excess, extra in ((under[j], self.lo_extra), (over[j], self.hi_extra)):
                bad = np.flatnonzero(excess > 1e-7)
                if bad.size:
                    ok = False
                    for i in _neighbours(kl, ks[bad]):
                        near = np.abs(ks[bad] - kl[i]) <= spacing
                        worst = float(excess[bad][near].max(initial=0.0))
                        extra[j, i] = min(max(extra[j, i], worst + BUMPS[name]), cap[j])
        kf = self.form.nodes.floor
        for leg in (0, 1):
            c = 3 + 3 * leg
            low = sole_height(self.robot, y[ks, c], y[ks, c + 1], y[ks, c + 2])
            bad = np.flatnonzero(self.swing[leg] & (low < -FLOOR_TOL))
            if bad.size:
                ok = False
                for i in _neighbours(kf, ks[bad]):
                    self.floor_extra[i] += float(-low[bad].min()) + FLOOR_BUMP
        return ok


def _lateral_rows(labels: Any, parts: LateralParts, ks: np.ndarray) -> np.ndarray:
    """(rows, samples ks) the 3-D parts of the limit block's rows (_Watch.lateral)."""
    out = np.zeros((len(labels), ks.size))
    reach = [i for i, name in enumerate(labels) if name == "reach"]
    out[reach] = parts.reach[ks].T
    ranges = [i for i, name in enumerate(labels) if name == "joint range"]
    out[ranges] = parts.pitch[ks].T
    return out


def _smoothed_swings(form: Formulation, y: np.ndarray, k0: int, sigma: float) -> np.ndarray:
    """The chain's coordinates with each swing inside the window low-pass filtered
    (Gaussian, ``sigma`` s), blended in and out by a C² smoothstep over its first and last
    fifth: the adapter's corrections (eqs. 7-9) kink a swing at single samples, and a
    correction from the spline cannot remove a kink (it is smooth), so the ZMP spiked
    between nodes (2.7 mm past the support region on 0.02 x 0.30 m, however tight
    the nodes around). Lift-off and touch-down are the chain's own."""
    if sigma <= 0.0:
        return y
    out = y.copy()
    T = form.T
    for ph in form.window.phases:
        if ph.swing is None:
            continue
        a, b = k0 + round(ph.start / T), k0 + round(ph.end / T)
        u = np.linspace(0.0, 1.0, b - a + 1)
        w = rest_to_rest(np.clip(np.minimum(u, 1.0 - u) / 0.2, 0.0, 1.0))
        c = 3 + 3 * ph.swing
        seg = y[a : b + 1, c : c + 3]
        smooth = gaussian_filter1d(seg, sigma / T, axis=0, mode="nearest")
        out[a : b + 1, c : c + 3] = seg + w[:, None] * (smooth - seg)
    return out


def make_executable(
    problem: Problem,
    gait: Gait,
    motion: Motion,
    opts: ExecOptions | None = None,
    deadline: float | None = None,
    iterations: int | None = None,
    settle: bool = False,
    grace: int = 0,
    met_stop: int | None = None,
    warm: Solution | None = None,
) -> Outcome:
    """The chain's ``motion`` made to keep every limit (see :mod:`planner.optimisation`).
    Rounds stop at ``opts.rounds``, at ``opts.max_iterations`` Ipopt iterations in all
    (both deterministic), or at ``deadline`` (``time.perf_counter()``; the one limit that
    depends on the machine, so that a request ends within the service's time budget): a
    solve starts only with ``opts.min_solve_time`` left and is stopped at the deadline
    (no solve at all: status ``out_of_time``, no motion). ``iterations`` caps the Ipopt
    iterations over all rounds, within a solve too (status ``max_iter``): a share of the
    work that does not depend on the machine's speed (planner.pipeline.attempts). The first solve
    starts cold; the later ones from the previous solve's multipliers
    (``form.warm_solver``). ``settle``: the settled solvers instead, whose cost weighs
    more and whose stop waits for it to settle (:data:`~planner.optimisation.nlp.SETTLED`;
    every start from the low swings). ``grace``: iterations more than ``iterations`` that a
    solve whose rows are as good as met may take, and the rounds after a round that met
    them (every start from the low swings: planner.pipeline.attempts.LOW_FIRST_GRACE).
    ``met_stop``: every solve ends once its rows have been met (within
    :data:`~planner.optimisation.nlp.MET_FLOOR`) for that many iterations
    (planner.pipeline.attempts.MET_ITERATIONS; status ``solved``); None: when Ipopt stops.
    ``warm``: the first solve starts from this solution of the same formulation on another
    problem (an atlas's neighbours, planner.memory) instead of from the start itself."""
    opts = opts or ExecOptions()
    robot, T, first = problem.robot, problem.sample_time, problem.first_leg
    form, built = formulation_for(gait, T, opts)
    bounds = form.bounds(robot)
    # A new phase structure's NLP is assembled from the compiled node functions within
    # the request (0.15-0.25 s, planner.optimisation.kernels): it counts in the budget.
    # The request's own window: a cached formulation serves every gait of the same phase
    # structure, wherever its window lies in time (form.window starts at 0).
    k0 = round(window_for(gait, WindowOptions()).t0 / T)
    y_plan = _smoothed_swings(form, coordinates(motion, first), k0, opts.smooth)
    n_win = round(form.window.duration / T) + 1
    kl, kc, kf = form.nodes.limit, form.nodes.clear, form.nodes.floor
    t_win = np.arange(n_win) * T
    x = np.zeros(form.n_x)
    lam: dict[str, Any] = {}  # the last full solve's multipliers (the next round's start)
    now = motion  # the motion the first solve starts from
    if warm is not None and warm.x.size in (form.n_c, form.n_x):
        xc = warm.x[: form.n_c].astype(float)  # (an atlas keeps the control points alone)
        x = np.concatenate([xc, form.lift @ xc])
        if warm.lam_g.size == form.n_g:  # (else x alone, from a cold start)
            lam_x = warm.lam_x if warm.lam_x.size == form.n_x else np.zeros(form.n_x)
            lam = {"lam_g0": warm.lam_g.astype(float), "lam_x0": lam_x.astype(float)}
        # The 3-D parts of the warm start's own motion, not of the motion it corrects: on
        # the atlas start's low swings they differ by up to 0.4 rad of foot pitch, and a
        # warm start that met every row (the node's own solution) was taken 18 iterations
        # away, to a motion whose lateral ZMP left the soles by 0.28 m (0.28 x 0.12 m).
        now = with_coordinates(
            motion, first, k0, y_plan[k0 : k0 + n_win] + form.correction(x, t_win)
        )
    watch = _Watch.of(form, problem, now, k0, lateral_parts(problem, gait, now))
    # The limit block's parameters at its nodes: the watch's (every sample), the support
    # region less the ZMP margin.
    margin = np.array([0.0, 0.0, 0.0, 0.0, opts.zmp_margin, -opts.zmp_margin])
    p_limit = watch.p[:, kl - watch.samples[0]] + margin[:, None]
    p_plan = y_plan[k0 + form.used].T
    iters, solve_time, status, rounds = 0, 0.0, "failed", 0
    viol: dict[str, float] = {}
    result: Motion | None = None
    # A warm start that overstretches a leg (reach rows broken: the chain stopped on an
    # unreachable ankle, or its swing passes at full stretch) is first made kinematically
    # valid, without the ZMP and torque rows: started from it whole, Ipopt went into
    # restoration at once and ended infeasible on 0.25 x 0.05 m. Elsewhere not: a first
    # kinematic solve took the paper's case from 11 to 66 iterations and lost 0.15 x 0.10.
    _, over = watch.excess(y_plan[k0 : k0 + n_win])
    labels = np.asarray(form.block("limit").labels)
    overstretched = bool((over[labels == "reach"] > 0.0).any())
    # (a warm start's own correction is its neighbours' solved one: no kinematic solve)
    kinematic_first = opts.kinematic_first and overstretched and warm is None
    cap = math.inf if iterations is None else iterations
    # A warm start's rows count as met within WARM_ROW_TOL: blended from an atlas's
    # neighbours it often meets them but for 1e-4 m² of one leg's reach² (0.1 mm of its
    # length, well inside the rows' 0.5 deg of knee margin), which took 9 iterations to
    # remove. The checks then hold the true limits at every sample, as for every plan.
    floor = MET_FLOOR if warm is None else WARM_ROW_TOL
    row_tol = ROW_TOL if warm is None else WARM_ROW_TOL
    # An atlas's warm start (multipliers given) that breaks a row by more than
    # WARM_GIVE_UP is dropped at once, as one that diverges is not solved again cold: the
    # planner's own starts follow (planner.pipeline.warm), whose time it would take.
    atlas_warm = warm is not None and bool(lam)
    give_up = WARM_GIVE_UP if atlas_warm else None
    solution: Solution | None = None
    met: Motion | None = None  # the latest full round's motion that met every row
    retried = False  # a diverged warm round was solved again cold
    for rounds in range(1, opts.rounds + 1):
        left = math.inf if deadline is None else deadline - form.deadline.clock()
        if left < opts.min_solve_time and rounds == 1:
            status, rounds = "out_of_time", 0
            break
        if rounds > 1 and (
            iters >= min(opts.max_iterations, cap + grace) or left < opts.min_solve_time
        ):
            rounds -= 1
            break
        y_now = y_plan[k0 : k0 + n_win] + form.correction(x, t_win)
        p_clear, dist = separating_lines(robot, y_now[kc], problem.boundary)
        lbg, ubg = bounds[0].copy(), bounds[1].copy()
        lbg[form.rows("clearance")] = (
            np.where(dist >= 0.0, np.minimum(opts.clearance, dist - 1e-5), opts.clearance).reshape(
                -1, order="F"
            )
            + watch.clear_rows()
            + watch.clear_3d(p_clear, k0)
        )
        lbg[form.rows("floor")] = _floor_bounds(form, y_now[kf], robot) + np.repeat(
            watch.floor_extra, 4
        )
        relax = rounds == 1 and kinematic_first
        # both the sagittal and the 3-D values within the bounds: the stricter of the two.
        # Not in a kinematic first solve: it makes the start's legs reach in the sagittal
        # plane, and the rounds after it in 3-D (with the 3-D parts from its start on
        # 0.10 x 0.20 m it ended locally infeasible after 21 iterations)
        sl, lat = form.rows("limit"), watch.lateral_at_nodes() * (not relax)
        lbg[sl] += (watch.lo_extra + np.maximum(-lat, 0.0)).reshape(-1, order="F")
        ubg[sl] -= (watch.hi_extra + np.maximum(lat, 0.0)).reshape(-1, order="F")
        # never an ill-posed row (Ipopt refuses lb > ub): the lateral part on top of a
        # tightened bound could otherwise cross it
        ubg[sl] = np.maximum(ubg[sl], lbg[sl])
        if relax:
            blk = form.block("limit")
            mask = np.tile(np.isin(blk.labels, RELAXED), blk.n_nodes)
            sl = form.rows("limit")
            lbg[sl] = np.where(mask, -np.inf, lbg[sl])
            ubg[sl] = np.where(mask, np.inf, ubg[sl])
        parts = (p_plan, p_limit, p_clear, watch.r)
        p = np.concatenate([a.reshape(-1, order="F") for a in parts])
        x_start = x
        t1 = time.perf_counter()
        with form.lock:
            form.deadline.arm(deadline)
            if met is None:
                form.deadline.watch(lbg, ubg, cap - iters, grace, met_stop, floor, give_up)
            else:  # a round met the rows: the grace is this one's
                form.deadline.watch(lbg, ubg, cap + grace - iters, 0.0, met_stop, floor)
            if settle:
                solver = form.settled_solver(warm=bool(lam))
            elif warm is not None and rounds == 1:
                solver = form.atlas_solver(warm=bool(lam))  # (the start is near a solution)
            else:
                solver = form.warm_solver if lam else form.solver
            sol = solver(x0=x, p=p, lbg=lbg, ubg=ubg, **lam)
            stats = solver.stats()
            # The callback's verdict, read before another solve may reset it.
            stop = form.deadline
            flags = (("stalled", stop.stalled), ("max_iter", stop.capped), ("solved", stop.met))
            why = next((name for name, on in flags if on), None)
            h = list(stop.history)  # the largest violation after iterations 20, 40, 60, last
        solve_time += time.perf_counter() - t1
        iters += int(stats.get("iter_count", 0))
        status = why or _status(str(stats.get("return_status", "")))
        x = np.asarray(sol["x"]).reshape(-1)
        x[form.n_c :] = form.lift @ x[: form.n_c]  # exact ties for the next warm start
        viol = form.violations(np.asarray(sol["g"]).reshape(-1), lbg, ubg)
        log.debug(
            "round %d: %s, %d iterations, %s, path %s",
            rounds,
            status,
            stats.get("iter_count"),
            viol,
            [h[i] for i in (19, 39, 59, -1) if len(h) > max(i, 0)],
        )
        y = y_plan[k0 : k0 + n_win] + form.correction(x, t_win)
        result = with_coordinates(motion, first, k0, y)
        solution = Solution(
            x.copy(), np.asarray(sol["lam_g"]).reshape(-1), np.asarray(sol["lam_x"]).reshape(-1)
        )
        if max(viol.values(), default=0.0) > row_tol:
            if (
                lam
                and not retried
                and not atlas_warm
                and status in ("stalled", "failed", "infeasible")
            ):
                # A warm round that diverged: once more from the same start, cold.
                retried, lam, x = True, {}, x_start
                continue
            break  # the problem itself is not met: another round would not help
        if relax:
            continue  # the kinematic solve: now the whole problem, from a cold start
        met = result
        lam = {"lam_g0": sol["lam_g"], "lam_x0": sol["lam_x"]}
        if problem.plane == "3d":
            watch.refresh(lateral_parts(problem, gait, result), k0)
        if watch.tighten(y) & _clear(problem, result, k0, n_win, watch):
            break  # (both run: each tightens its own rows for the next round)
    return Outcome(
        result,
        status,
        iters,
        round(solve_time, 4),
        round(form.build_time if built else 0.0, 4),
        rounds,
        {k: round(v, 6) for k, v in viol.items()},
        (form.n_x, form.n_g),
        kinematic_first,
        met if met is not result else None,
        solution,
    )


def _clear(problem: Problem, m: Motion, k0: int, n: int, watch: _Watch) -> bool:
    """Every leg outline outside the safety boundary at every sample of the window; where
    one is not, the clearance nodes around the contact get a larger margin next round."""
    sl = slice(k0, k0 + n)
    part = replace(
        m,
        t=m.t[sl],
        hip_x=m.hip_x[sl],
        hip_z=m.hip_z[sl],
        trunk=m.trunk[sl],
        left=_cut(m.left, sl),
        right=_cut(m.right, sl),
    )
    try:
        pose = legs(problem.robot, part)
    except KinematicsError:
        return False
    ob = problem.obstacle
    box = Boundary(ob.distance, ob.distance + ob.width, ob.height)
    shift: dict[str, np.ndarray] | None = None
    if watch.parts is not None and watch.parts.knee is not None:
        first = problem.first_leg
        k = watch.parts.knee[sl]
        shift = {first: k[:, 0].T, other(first): k[:, 1].T}
    hits = np.flatnonzero(leg_clearances(problem.robot, pose, problem.boundary, box, shift)["hits"])
    kc = watch.form.nodes.clear
    for i in _neighbours(kc, hits):
        watch.clear_extra[i] += CLEAR_BUMP
    return hits.size == 0


def _cut(f: FootTrack, sl: slice) -> FootTrack:
    return FootTrack(f.x[sl], f.z[sl], f.pitch[sl], f.support[sl])


def _status(s: str) -> str:
    return {
        "Solve_Succeeded": "solved",
        "Solved_To_Acceptable_Level": "solved",
        "Maximum_Iterations_Exceeded": "max_iter",
        "Maximum_WallTime_Exceeded": "max_time",
        "User_Requested_Stop": "max_time",
        "Infeasible_Problem_Detected": "infeasible",
    }.get(s, "failed")


def fitted_solution(problem: Problem, gait: Gait, start: Motion, target: Motion) -> Solution:
    """The decision vector whose correction on ``start`` comes nearest ``target`` inside
    the window (least squares per coordinate over its free control points), without
    multipliers: how an atlas node's solved motion is carried onto the atlas start
    (planner.sweep) before it is solved from there."""
    opts = ExecOptions()
    T, first = problem.sample_time, problem.first_leg
    form, _ = formulation_for(gait, T, opts)
    k0 = round(window_for(gait, WindowOptions()).t0 / T)
    n_win = round(form.window.duration / T) + 1
    y_plan = _smoothed_swings(form, coordinates(start, first), k0, opts.smooth)
    want = coordinates(target, first)[k0 : k0 + n_win] - y_plan[k0 : k0 + n_win]
    B = form.spline.basis(np.arange(n_win) * T)
    parts = []
    for c, f in enumerate(form.free):
        if f.size:
            parts.append(np.linalg.lstsq(B[:, f], want[:, c], rcond=None)[0])
    xc = np.concatenate(parts) if parts else np.zeros(0)
    x = np.concatenate([xc, form.lift @ xc])
    return Solution(x, np.zeros(0), np.zeros(0))
