"""The planner's second stage: an optimal control problem that makes a motion executable.

The paper's chain (§IV, Fig. 8) plans the crossing with heuristics — P1/P2 points, a
hip-height polynomial (eq. 6), a local adapter (eqs. 7-9) — that know nothing of the
robot's joint ranges, speeds or torques. On HRP-2 its plan for the paper's own case asks
the trailing hip for 15° more extension than it has and 2.2x its speed limit. Here the
crossing is posed again as a nonlinear program (CasADi, Ipopt) whose constraints are the
robot's true limits, with the chain's motion as the warm start:

- motion: the chain's nine coordinates y = (hip x, hip z, trunk pitch, and per leg ankle
  x, ankle z, foot angle) *plus a correction* δ(t), a quartic B-spline per coordinate
  over the window of :func:`planner.refine.grid.window_for` (the step before the
  obstacle to the step after it). Hip and trunk corrections are free inside the window
  (zero with three derivatives at its ends: the motion joins the chain's plan up to the
  jerk); an ankle's only where the basis lies inside that leg's swing, so a stance foot
  stays exactly on its foothold, flat, and a swing lands where the chain lands it;
- rows at 5 ms samples of the window ("nodes"), each evaluated from the samples before,
  at and after it by the same second differences the checks use, so that a row at a
  node *is* the check at that sample: the multibody ZMP inside the support region less
  a margin (§III), every joint within its range (the knee also above q_min, §IV.A),
  every joint speed and torque within the robot's limit times ``limit_share``, the swing
  soles above the floor, and every leg outline point on the safe side of a separating
  line of the safety boundary (eq. 3's boundary; the line per node and leg part is
  chosen from the current motion, a parameter);
- cost: joint accelerations and speeds (smoothness, and swing feet no higher than they
  need), plus a small pull to the chain's motion.

The structure depends on the robot, the sample time and the window's durations (the
step times), so a worker builds it once (:func:`formulation_for`, cached) and a request
only sets parameters and solves. The solution is resampled at every 5 ms sample and
checked by the same checks as every plan (:mod:`planner.checks`); where a check fails
between nodes, the lines and the rows' positions are updated from the new motion and it
is solved again (at most ``rounds`` times).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np
from scipy.interpolate import BSpline

from planner.checks import support_interval
from planner.dynamics import leg_joint_torques
from planner.footholds import Gait, Side, other
from planner.kinematics import KinematicsError, Pose, joints_from_angles, leg_ik, link_states
from planner.motion import FootTrack, Motion, legs
from planner.multibody import zmp_terms
from planner.problem import Boundary, Problem
from planner.refine.grid import GridOptions, Window, window_for
from planner.robot import G, RobotModel

DEGREE = 4  # quartic correction: C³, so a breakpoint does not kick the 2nd-difference ZMP
JOINTS = ("hip", "knee", "ankle")
# Leg outline parts and the points of each a clearance row constrains per node (the ones
# nearest the separating line in the current motion: a parameter).
PARTS = ("thigh", "shank", "foot")
POINTS_PER_PART = (1, 3, 2)


@dataclass(frozen=True)
class ExecOptions:
    """Discretisation, margins and weights of the executable-motion problem."""

    # Spline intervals per single support: the crossing steps need more freedom than the
    # step before and after.
    intervals_crossing: int = 14
    intervals_outer: int = 6
    zmp_spacing: float = 0.02  # s, between ZMP/limit nodes in single support
    ds_near: float = 0.03  # s, every sample this close to a double support is a node
    clear_spacing: float = 0.01  # s, between clearance nodes (crossing steps only)
    zmp_margin: float = 0.012  # m, ZMP kept this far inside the support region at nodes
    clearance: float = 0.004  # m, outline points kept this far outside the boundary
    range_margin: float = math.radians(0.5)  # rad, inside each joint range
    limit_share: float = 0.92  # of the speed and torque limits, at nodes
    floor: float = 0.0005  # m, swing soles above the floor at nodes
    w_acc: float = 1e-4  # cost: joint accelerations² (rad²/s⁴) per second
    w_speed: float = 1e-2  # cost: joint speeds² per second
    w_pull: float = 1.0  # cost: correction² (m², rad²) per control point
    rounds: int = 3  # solves at most (lines and points updated between them)
    max_iter: int = 300


IPOPT: dict[str, Any] = {
    "ipopt.linear_solver": "mumps",  # shipped with the wheel; never an HSL solver
    "ipopt.mumps_pivot_order": 0,
    "ipopt.tol": 1e-5,
    "ipopt.constr_viol_tol": 1e-6,
    "ipopt.acceptable_tol": 1e-3,
    "ipopt.acceptable_constr_viol_tol": 1e-6,
    "ipopt.acceptable_iter": 5,
    "ipopt.print_level": 5 if __import__("os").environ.get("EXEC_DEBUG") else 0,
    "ipopt.sb": "yes",
    "print_time": False,
}


# The spline ------------------------------------------------------------------------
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
        crossing = p.swing is not None and i in (2, 4)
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
        for p in window.phases:
            if p.swing == leg:
                ok |= (a >= p.start - 1e-9) & (b <= p.end + 1e-9)
        out += [inner[ok[inner]]] * 3
    return out


def swinging(window: Window, leg: int, t: np.ndarray) -> np.ndarray:
    out = np.zeros(np.shape(t), dtype=bool)
    for p in window.phases:
        if p.swing == leg:
            out |= (t > p.start + 1e-9) & (t < p.end - 1e-9)
    return out


# Nodes -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Nodes:
    limit: np.ndarray  # int, window samples with ZMP, joint, speed, torque, floor rows
    clear: np.ndarray  # int, window samples with clearance rows


def nodes_for(window: Window, T: float, opts: ExecOptions) -> Nodes:
    n = round(window.duration / T) + 1
    t = np.arange(n) * T
    k = np.arange(n)
    near = np.zeros(n, dtype=bool)
    for p in window.phases:
        if p.swing is None:
            near |= (t > p.start - opts.ds_near - 1e-9) & (t < p.end + opts.ds_near + 1e-9)
    lim = near | (k % max(1, round(opts.zmp_spacing / T)) == 0)
    lim[:2] = lim[-2:] = False  # joined to the chain's plan there
    cross = np.zeros(n, dtype=bool)
    for i in (1, 2, 3, 4, 5):  # the first crossing to the second, with the straddle
        p = window.phases[i]
        cross |= (t >= p.start - 1e-9) & (t <= p.end + 1e-9)
    for i in (0, 6):  # the last and first half second of the outer steps
        p = window.phases[i]
        cross |= (
            (t >= p.end - 0.5) & (t <= p.end) if i == 0 else (t <= p.start + 0.5) & (t >= p.start)
        )
    clear = cross & (k % max(1, round(opts.clear_spacing / T)) == 0)
    return Nodes(np.flatnonzero(lim), np.flatnonzero(clear))


# The NLP ---------------------------------------------------------------------------
def _pose(robot: RobotModel, y: Any) -> Pose:
    legs = [leg_ik(robot, y[0], y[1], y[3 + 3 * i], y[4 + 3 * i], y[5 + 3 * i]) for i in (0, 1)]
    return Pose(y[0], y[1], y[2], legs[0], legs[1])


def _joints(pose: Pose) -> list[Any]:
    """The six joint angles (first leg's hip, knee, ankle, then the second's)."""
    out = []
    for leg in (pose.left, pose.right):
        j = joints_from_angles(pose.trunk, leg)
        out += [j.hip, j.knee, j.ankle]
    return out


def node_function(robot: RobotModel, T: float) -> ca.Function:
    """(y[k-1], y[k], y[k+1], w) -> ZMP numerator and denominator (over m g), joints,
    joint speeds, joint torques at sample k; w = (a1, b1, a2, b2): each leg's share of
    the ground reaction a + b p (p the ZMP)."""
    ys = [ca.SX.sym(n, 9) for n in ("ym", "y0", "yp")]
    w = ca.SX.sym("w", 4)
    poses = [_pose(robot, y) for y in ys]
    links = [link_states(robot, p) for p in poses]
    acc = []
    for i in range(7):
        c = [links[d][i].com() for d in range(3)]
        phi = [links[d][i].phi for d in range(3)]
        acc.append(
            tuple(
                (v[2] - 2 * v[1] + v[0]) / (T * T)
                for v in ([c[d][0] for d in range(3)], [c[d][1] for d in range(3)], phi)
            )
        )
    num, den = zmp_terms(links[1], acc)
    mg = robot.total_mass * G
    p = num / den
    tau = leg_joint_torques(robot, links[1], acc, p, (w[0] + w[1] * p, w[2] + w[3] * p))
    q = [_joints(pz) for pz in poses]
    speed = [(q[2][j] - q[0][j]) / (2 * T) for j in range(6)]
    qacc = [(q[2][j] - 2 * q[1][j] + q[0][j]) / (T * T) for j in range(6)]
    torques = [tau[f"{s}_{j}"] for s in ("left", "right") for j in JOINTS]
    y = ys[1]
    reach = [(y[3 + 3 * i] - y[0]) ** 2 + (y[4 + 3 * i] - y[1]) ** 2 for i in (0, 1)]
    outs = [num / mg, den / mg, *(ca.vertcat(*v) for v in (q[1], speed, torques, qacc, reach))]
    return ca.Function("node", [*ys, w], outs)


def outline_function(robot: RobotModel) -> ca.Function:
    """(y, point params) -> the world positions of the chosen outline points, per leg and
    part (POINTS_PER_PART points of each, local coordinates as parameters), and the two
    sole corners of each foot (x, z)."""
    y = ca.SX.sym("y", 9)
    npts = sum(POINTS_PER_PART)
    loc = ca.SX.sym("loc", 2, 2 * npts)
    pose = _pose(robot, y)
    ls = link_states(robot, pose)
    out = []
    soles = []
    for leg in (0, 1):
        col = leg * npts
        for part, m in zip(PARTS, POINTS_PER_PART, strict=True):
            link = ls[1 + 3 * leg + PARTS.index(part)]
            for _ in range(m):
                px, pz = link.point(loc[0, col], loc[1, col])
                out.append(ca.vertcat(px, pz))
                col += 1
        foot = ls[3 + 3 * leg]
        for px in (-robot.foot.heel, robot.foot.toe):
            soles.append(foot.point(px, -robot.ankle_height)[1])
    return ca.Function("outline", [y, loc], [ca.horzcat(*out), ca.vertcat(*soles)])


@dataclass
class Formulation:
    robot: RobotModel
    window: Window
    opts: ExecOptions
    T: float
    spline: Spline
    free: list[np.ndarray]
    nodes: Nodes
    n_x: int  # decision variables: the free control points, then the lifted corrections
    n_c: int  # free control points
    used: np.ndarray  # int, window samples the rows read (the lifted ones among them)
    lift: Any  # (n_x - n_c, n_c) sparse: the lifted corrections from the control points
    solver: ca.Function
    lbg: np.ndarray
    ubg: np.ndarray
    groups: list[tuple[str, int]]
    swing: np.ndarray  # (2, n_limit nodes) bool: the leg swings there
    floor_rows: np.ndarray  # (n, 3) int per floor row: window sample, leg, heel 0 / toe 1
    build_time: float
    lock: threading.Lock = field(default_factory=threading.Lock)

    def scatter(self) -> np.ndarray:
        """(9 n_ctrl, n_c): column-major control points from the free ones."""
        n = self.spline.n_ctrl
        S = np.zeros((9 * n, self.n_c))
        k = 0
        for c, f in enumerate(self.free):
            S[f + c * n, k + np.arange(f.size)] = 1.0
            k += f.size
        return S

    def correction(self, x: np.ndarray, t: np.ndarray) -> np.ndarray:
        """δ (n, 9) at local times t."""
        ctrl = (self.scatter() @ x[: self.n_c]).reshape(9, self.spline.n_ctrl)
        return self.spline.basis(t) @ ctrl.T

    def rows(self, name: str) -> slice:
        k = 0
        for nm, n in self.groups:
            if nm == name:
                return slice(k, k + n)
            k += n
        raise KeyError(name)

    def violations(self, g: np.ndarray, lbg: np.ndarray) -> dict[str, float]:
        v = np.maximum(np.maximum(lbg - g, g - self.ubg), 0.0)
        out: dict[str, float] = {}
        k = 0
        for name, n in self.groups:
            out[name] = max(out.get(name, 0.0), float(v[k : k + n].max(initial=0.0)))
            k += n
        return out


def build(robot: RobotModel, window: Window, T: float, opts: ExecOptions) -> Formulation:
    t0 = time.perf_counter()
    spl = spline_for(window, opts)
    free = free_points(window, spl)
    nodes = nodes_for(window, T, opts)
    n_c = int(sum(f.size for f in free))  # free control points
    nl, nc = nodes.limit.size, nodes.clear.size
    npts = 2 * sum(POINTS_PER_PART)
    kl = nodes.limit
    # Lifting: the correction at every sample a row reads is a variable of its own, tied
    # to the control points by a linear equality row, so a nonlinear row depends on the
    # few variables of its own samples (derivatives then cost a few directions per node
    # instead of one per control point: without it the build took 140 s, 2 s a Hessian).
    used = np.unique(np.concatenate([kl - 1, kl, kl + 1, nodes.clear]))
    B = spl.basis(used * T)
    lift_rows = []  # (coordinate, position in used, basis row over the free points)
    for c, f in enumerate(free):
        Bc = B[:, f]
        for i in np.flatnonzero(np.any(np.abs(Bc) > 1e-14, axis=1)):
            lift_rows.append((c, int(i)))
    n_v = len(lift_rows)
    n_x = n_c + n_v
    X = ca.SX.sym("x", n_x)
    # Parameters: the plan's coordinates at the used samples; support bounds and
    # reaction shares per limit node; lines (normal, offset) and local points per
    # clearance node and chosen outline point.
    P_y = ca.SX.sym("py", 9, used.size)
    P_lo, P_hi = ca.SX.sym("lo", 1, nl), ca.SX.sym("hi", 1, nl)
    P_w = ca.SX.sym("w", 4, nl)
    P_line = ca.SX.sym("line", 3, npts * nc)  # n_x, n_z, offset
    P_loc = ca.SX.sym("loc", 2, npts * nc)
    params = [P_y, P_lo, P_hi, P_w, P_line, P_loc]
    P = ca.vertcat(*[ca.vec(p) for p in params])
    Y = ca.SX(P_y)
    V = X[n_c:]
    for j, (c, i) in enumerate(lift_rows):
        Y[c, i] = P_y[c, i] + V[j]
    pos = {int(k): i for i, k in enumerate(used)}

    def at(k: np.ndarray) -> Any:  # (9, len(k)) coordinates at window samples k
        return Y[:, [pos[int(x)] for x in k]]

    node = node_function(robot, T).map(nl)
    num, den, q, speed, tau, qacc, reach = node(at(kl - 1), at(kl), at(kl + 1), P_w)
    g: list[Any] = []
    lb: list[np.ndarray] = []
    ub: list[np.ndarray] = []
    groups: list[tuple[str, int]] = []

    def add(name: str, expr: Any, lo: Any, hi: Any) -> None:
        e = ca.vec(expr)
        n = e.numel()
        g.append(e)
        lb.append(np.broadcast_to(np.asarray(lo, float), (n,)).copy())
        ub.append(np.broadcast_to(np.asarray(hi, float), (n,)).copy())
        groups.append((name, n))

    m = opts.zmp_margin
    add("zmp low", num - (P_lo + m) * den, 0.0, np.inf)
    add("zmp high", (P_hi - m) * den - num, 0.0, np.inf)
    jl = robot.joint_limits
    rng = []
    for name in JOINTS:
        lo, hi = getattr(jl, name)
        if name == "knee":
            lo = max(lo, robot.knee_min)
        rng.append((lo + opts.range_margin, hi - opts.range_margin))
    lo_q = np.tile(np.array([r[0] for r in rng] * 2)[:, None], (1, nl))
    hi_q = np.tile(np.array([r[1] for r in rng] * 2)[:, None], (1, nl))
    add("joint range", q, lo_q.T.reshape(-1), hi_q.T.reshape(-1))
    # Speeds and torques as shares of their limits (rows of order 1).
    if robot.speed_limits is not None:
        v = np.array([getattr(robot.speed_limits, j) for j in JOINTS] * 2)
        add("joint speed", speed / ca.DM(v), -opts.limit_share, opts.limit_share)
    if robot.torque_limits is not None:
        u = np.array([getattr(robot.torque_limits, j) for j in JOINTS] * 2)
        add("joint torque", tau / ca.DM(u), -opts.limit_share, opts.limit_share)
    # Reach: every leg short of straight at the nodes (the knee row bounds it too, but
    # this one stays smooth where a trial point overstretches a leg).
    lu, ll = robot.thigh_length, robot.shank_length
    q_min = max(robot.knee_min, jl.knee[0]) + opts.range_margin
    add("reach", reach, 0.0, lu * lu + ll * ll + 2 * lu * ll * math.cos(q_min))
    swing = np.stack([swinging(window, leg, kl * T) for leg in (0, 1)])
    # Floor: the swing soles' corners at limit nodes (a stance sole cannot move).
    outline = outline_function(robot)
    sw_k = np.flatnonzero(swing.any(axis=0))
    floor_rows = np.zeros((0, 3), dtype=int)
    if sw_k.size:
        zeros = ca.DM.zeros(2, npts * sw_k.size)
        _, soles = outline.map(sw_k.size)(at(kl[sw_k]), zeros)
        # soles: (4, n) heel and toe of the first leg, then of the second (column-major)
        which = [
            (i, leg, c)
            for i, kk in enumerate(sw_k)
            for leg in (0, 1)
            if swing[leg, kk]
            for c in (0, 1)
        ]
        rows = ca.vec(soles)[[4 * i + 2 * leg + c for i, leg, c in which]]
        floor_rows = np.array([(kl[sw_k[i]], leg, c) for i, leg, c in which], dtype=int)
        add("floor", rows, opts.floor, np.inf)
    # Clearance at clearance nodes: n . p >= offset + clearance, for the chosen points.
    pts, _ = outline.map(nc)(at(nodes.clear), P_loc)
    add(
        "clearance",
        P_line[0, :] * pts[0, :] + P_line[1, :] * pts[1, :] - P_line[2, :],
        opts.clearance,
        np.inf,
    )
    # The lifted corrections are the spline's at their samples (linear rows).
    from scipy.sparse import csc_matrix

    offs = np.concatenate([[0], np.cumsum([f.size for f in free])])
    rr, cc, vv = [], [], []
    for j, (c, i) in enumerate(lift_rows):
        row = B[i, free[c]]
        nz = np.flatnonzero(np.abs(row) > 1e-14)
        rr += [j] * nz.size
        cc += list(offs[c] + nz)
        vv += list(row[nz])
    L_np = csc_matrix((vv, (rr, cc)), shape=(n_v, n_c))
    add("lift", V - ca.mtimes(ca.DM(L_np), X[:n_c]), 0.0, 0.0)
    # Cost: joint accelerations and speeds at the limit nodes, a pull to the plan.
    dt = opts.zmp_spacing
    f = (
        opts.w_acc * dt * ca.sumsqr(qacc)
        + opts.w_speed * dt * ca.sumsqr(speed)
        + opts.w_pull * ca.sumsqr(X[:n_c])
    )
    G_ = ca.vertcat(*g)
    ipopt = dict(IPOPT)
    ipopt["ipopt.max_iter"] = opts.max_iter
    solver = ca.nlpsol("executable", "ipopt", {"x": X, "p": P, "f": f, "g": G_}, ipopt)
    return Formulation(
        robot,
        window,
        opts,
        T,
        spl,
        free,
        nodes,
        n_x,
        n_c,
        used,
        L_np,
        solver,
        np.concatenate(lb),
        np.concatenate(ub),
        groups,
        swing,
        floor_rows,
        time.perf_counter() - t0,
    )


def _scatter(free: list[np.ndarray], n_ctrl: int, n_x: int) -> Any:
    from scipy.sparse import csc_matrix

    rows, cols = [], []
    k = 0
    for c, f in enumerate(free):
        rows += list(f + c * n_ctrl)
        cols += list(range(k, k + f.size))
        k += f.size
    return csc_matrix((np.ones(len(rows)), (rows, cols)), shape=(9 * n_ctrl, n_x))


def _sparse(a: np.ndarray) -> Any:
    from scipy.sparse import csc_matrix

    return csc_matrix(np.where(np.abs(a) < 1e-14, 0.0, a))


_CACHE: dict[Any, Formulation] = {}
_CACHE_LOCK = threading.Lock()


def formulation_for(
    robot: RobotModel, gait: Gait, T: float, opts: ExecOptions
) -> tuple[Formulation, bool]:
    window = window_for(gait, GridOptions())
    key = (robot, window.structure(), T, opts)
    with _CACHE_LOCK:
        f = _CACHE.get(key)
        if f is not None:
            return f, False
        f = build(robot, window, T, opts)
        _CACHE[key] = f
        return f, True


# A request -------------------------------------------------------------------------
@dataclass(frozen=True)
class Outcome:
    """The second stage's result: the motion (None when Ipopt gave nothing usable)."""

    motion: Motion | None
    status: str  # Ipopt's outcome of the last solve (solved, max_iter, infeasible, ...)
    iterations: int  # over every solve
    solve_time: float  # s, over every solve
    build_time: float  # s, 0 when the solver was already built
    rounds: int  # solves
    violations: dict[str, float]  # largest row violation per group, last solve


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


def _lines(
    robot: RobotModel, y: np.ndarray, b: Boundary, npts: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Separating lines and the points they hold, per clearance node (rows of y): for
    each leg part, the supporting line of the boundary through its nearer top corner
    whose normal leaves the part farthest away (the signed distance for a convex part),
    and the part's POINTS_PER_PART outline points nearest that line."""
    n = y.shape[0]
    theta = np.linspace(0.0, np.pi, 73)
    nx, nz = np.cos(theta), np.sin(theta)
    cx = np.where(theta <= np.pi / 2, b.x1, b.x0)
    off = nx * cx + nz * b.top  # (73,)
    line = np.zeros((3, npts, n))
    loc = np.zeros((2, npts, n))
    dist = np.zeros((npts, n))
    pose = _pose(robot, y.T)
    ls = link_states(robot, pose)
    col = 0
    for leg in (0, 1):
        for part, m in zip(PARTS, POINTS_PER_PART, strict=True):
            link = ls[1 + 3 * leg + PARTS.index(part)]
            local = np.asarray(getattr(robot.outlines, part), dtype=float)
            px, pz = link.point(local[:, 0][:, None], local[:, 1][:, None])  # (pts, n)
            d = px[:, :, None] * nx + pz[:, :, None] * nz - off  # (pts, n, 73)
            best = np.argmax(d.min(axis=0), axis=1)  # (n,)
            dd = d[:, np.arange(n), best]  # (pts, n)
            order = np.argsort(dd, axis=0)[:m]  # (m, n) nearest points
            for j in range(m):
                line[:, col, :] = np.stack([nx[best], nz[best], off[best]])
                loc[:, col, :] = local[order[j]].T
                dist[col] = np.take_along_axis(dd, order[j][None, :], axis=0)[0]
                col += 1
    return (
        line.reshape(3, -1, order="F"),
        loc.reshape(2, -1, order="F"),
        dist.reshape(-1, order="F"),
    )


def _shares(m: Motion, first: Side, k: np.ndarray) -> np.ndarray:
    """(4, n) each leg's share of the ground reaction a + b p at plan samples k: 1 on a
    single stance foot, split by the ZMP's position between the ankles in double support
    (:func:`planner.dynamics.support_weights`)."""
    a, b = m.foot(first), m.foot(other(first))
    sa, sb = a.support[k], b.support[k]
    xa, xb = a.x[k], b.x[k]
    w = np.zeros((4, k.size))
    w[0] = np.where(sa & ~sb, 1.0, 0.0)
    w[2] = np.where(sb & ~sa, 1.0, 0.0)
    ds = sa & sb
    gap = xb - xa
    apart = ds & (np.abs(gap) > 1e-6)
    side = ds & ~apart
    w[0, side] = w[2, side] = 0.5
    g = np.where(apart, gap, 1.0)
    # leg a's share (x_b - p) / (x_b - x_a); leg b's (p - x_a) / (x_b - x_a)
    w[0] = np.where(apart, xb / g, w[0])
    w[1] = np.where(apart, -1.0 / g, 0.0)
    w[2] = np.where(apart, -xa / g, w[2])
    w[3] = np.where(apart, 1.0 / g, 0.0)
    return w


def make_executable(
    problem: Problem, gait: Gait, motion: Motion, opts: ExecOptions | None = None
) -> Outcome:
    """The chain's ``motion`` made to keep every limit (see the module docstring)."""
    opts = opts or ExecOptions()
    robot, T, first = problem.robot, problem.sample_time, problem.first_leg
    form, built = formulation_for(robot, gait, T, opts)
    k0 = round(form.window.t0 / T)
    y_plan = coordinates(motion, first)
    n_win = round(form.window.duration / T) + 1
    kl, kc = form.nodes.limit, form.nodes.clear
    lo, hi = support_interval(robot, motion)
    npts = 2 * sum(POINTS_PER_PART)
    fixed = [
        y_plan[k0 + form.used].T,
        lo[k0 + kl][None, :],
        hi[k0 + kl][None, :],
        _shares(motion, first, k0 + kl),
    ]
    x = np.zeros(form.n_x)
    t_win = np.arange(n_win) * T
    iters, solve_time, status, viol, rounds = 0, 0.0, "not_started", {}, 0
    result: Motion | None = None
    for rounds in range(1, opts.rounds + 1):
        y_now = y_plan[k0 + kc] + form.correction(x, kc * T)
        line, loc, dist = _lines(robot, y_now, problem.boundary, npts)
        lbg = form.lbg.copy()
        # A row the motion cannot meet where nothing can move (a stance foot next to the
        # boundary, a sole just lifting off) asks only not to get worse there.
        cl = form.rows("clearance")
        lbg[cl] = np.where(dist >= 0.0, np.minimum(opts.clearance, dist - 1e-5), opts.clearance)
        if form.floor_rows.size:
            fr = form.floor_rows
            y_f = y_plan[k0 + fr[:, 0]] + form.correction(x, fr[:, 0] * T)
            px = np.where(fr[:, 2] == 0, -robot.foot.heel, robot.foot.toe)
            zc, pc = (
                y_f[np.arange(len(fr)), 4 + 3 * fr[:, 1]],
                y_f[np.arange(len(fr)), 5 + 3 * fr[:, 1]],
            )
            sole = zc + np.sin(pc) * px - np.cos(pc) * robot.ankle_height
            lbg[form.rows("floor")] = np.minimum(opts.floor, sole - 1e-6)
        p = np.concatenate(
            [np.asarray(a, float).reshape(-1, order="F") for a in (*fixed, line, loc)]
        )
        t1 = time.perf_counter()
        with form.lock:
            sol = form.solver(x0=x, p=p, lbg=lbg, ubg=form.ubg)
            stats = form.solver.stats()
        solve_time += time.perf_counter() - t1
        iters += int(stats.get("iter_count", 0))
        status = str(stats.get("return_status", "unknown"))
        x = np.asarray(sol["x"]).reshape(-1)
        x[form.n_c :] = form.lift @ x[: form.n_c]  # exact ties for the next warm start
        viol = form.violations(np.asarray(sol["g"]).reshape(-1), lbg)
        y = y_plan[k0 : k0 + n_win] + form.correction(x, t_win)
        result = with_coordinates(motion, first, k0, y)
        if max(viol.values(), default=0.0) > 1e-4:
            break  # the problem itself is not met: another round would not help
        if _clear_between_nodes(problem, result, k0, n_win):
            break
    return Outcome(
        result,
        _status(status),
        iters,
        round(solve_time, 4),
        round(form.build_time if built else 0.0, 4),
        rounds,
        {k: round(v, 6) for k, v in viol.items()},
    )


def _clear_between_nodes(problem: Problem, m: Motion, k0: int, n: int) -> bool:
    """Whether every leg outline stays outside the safety boundary at every sample of
    the window (the lines were chosen at the nodes; another round re-chooses them)."""
    from planner.checks import leg_clearances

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
    return not bool(leg_clearances(problem.robot, pose, problem.boundary, box)["hits"].any())


def _cut(f: FootTrack, sl: slice) -> FootTrack:
    return FootTrack(f.x[sl], f.z[sl], f.pitch[sl], f.support[sl])


def _status(s: str) -> str:
    return {
        "Solve_Succeeded": "solved",
        "Solved_To_Acceptable_Level": "solved",
        "Maximum_Iterations_Exceeded": "max_iter",
        "Maximum_WallTime_Exceeded": "max_time",
        "Infeasible_Problem_Detected": "infeasible",
    }.get(s, "failed")
