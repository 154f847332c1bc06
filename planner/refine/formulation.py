"""The step-over NLP assembled, and its Ipopt solver built once per structure.

Everything that changes from one request to the next — the analytic plan's samples at
the nodes, footholds, support regions, ZMP reference, safety boundary, bounds μ, ε, δ,
floor heights and joint bounds — is a *parameter*; the structure depends only on the
robot model, the sample time and the window's phase pattern (durations per phase), which
all step-over plans with the same step times share. So a worker builds the solver once
(:func:`formulation_for`, cached) and every later request only solves.

Formulation choices (measured on this machine, see bench/refine.py and the README): one
SX graph (the node functions mapped over the nodes and inlined), exact Hessian of the
Lagrangian, Ipopt with MUMPS (AMD ordering); no code generation (gcc time far above any
gain). The correction at every sample a row reads is *lifted* (:class:`Lifting`): its
own variables, tied to the control points by linear equality rows, so each nonlinear
row depends on a few variables of its own samples instead of on every control point
under the basis there — the Hessian is the node Hessians side by side (2.1 M SX
instructions instead of 4.8 M, 17 instead of 38 ms per iteration) and the build
halves.

Parameter vector, in order: the plan's coordinates at the samples before, at and after
every node (three 9 x n_nodes blocks, column-major), then per ZMP node the ZMP
reference and the ZMP's lower and upper bound (the support region less the margin μ,
intersected with the error bound ε around the reference), then the safety boundary
(x0, x1, top), δ per clearance slot, the floor height of each leg's sole corners at
every node (2 x n_nodes, column-major), and the gradient of the plan's ZMP with respect
to the coordinates at the samples before, at and after every sample that is not a ZMP
node (27 x n_lin, column-major). The joint bounds are the joint rows' lbg/ubg.

Between the ZMP nodes, every other sample of the window has one *linearised* ZMP row:
p_plan + ∇p · (δ[k−1], δ[k], δ[k+1]) within the support region, the margin and the error
bound (those bounds are the rows' lbg/ubg, set per request). Linear in the unknowns, so
they add nothing to the Hessian; they stop the correction from spoiling a sample the
nodes do not see — the analytic plan has single-sample ZMP error spikes (a kink in a
swing polynomial), where the ZMP is most sensitive to a change of the hip height
(measured: 3.7 -> 4.8 mm at such a sample 5 ms from a node without them).
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np
from scipy.sparse import csc_matrix

from planner.ipopt_callback import IterationCallback
from planner.refine import costs
from planner.refine.constraints import (
    Rows,
    clearance_rows,
    floor_rows,
    geometry_function,
    joint_rows,
    part_points,
    zmp_function,
    zmp_rows,
)
from planner.refine.grid import Grid, GridOptions, Window, grid_for
from planner.refine.variables import Layout, layout_for, swinging
from planner.robot import RobotModel

LIFT = True  # the correction at the rows' samples as variables (see Lifting)
LINEARISED = False
# ZMP nodes placed per request at the plan's own worst ZMP-error and worst-margin samples
# of the window (their basis rows are parameters), so a constraint sits where the plan is
# tightest even between the fixed nodes.
MOVABLE = 2  # linearised ZMP rows between the nodes (see the module docstring)
# Joint rows placed per request at the plan's own sample closest to each joint bound (a
# lower and an upper one per joint and leg: 12), the bound being the robot's limit or,
# where the plan goes beyond it, the plan's own extreme — which the plan reaches at one
# sample, usually between nodes, where a correction could otherwise push past it.
MOVABLE_JOINTS = 12
HESS_CSE = False  # our own Hessian of the Lagrangian, with common subexpressions eliminated
MAX_ITER = 200  # Ipopt iterations: a safety net, the wall-time limit is the real budget
MAX_WALL_TIME = 60.0  # s, absolute cap; a request's own budget is the callback's deadline
IPOPT_OPTIONS: dict[str, Any] = {
    "ipopt.linear_solver": "mumps",  # shipped with the wheel; never an HSL solver
    "ipopt.mumps_pivot_order": 0,  # AMD: measured faster than the automatic choice
    "ipopt.hessian_approximation": "exact",
    "ipopt.tol": 1e-6,
    "ipopt.constr_viol_tol": 1e-7,  # m (rows are in metres): far below the margins
    "ipopt.acceptable_tol": 1e-4,
    "ipopt.acceptable_constr_viol_tol": 1e-7,
    "ipopt.acceptable_iter": 5,
    "ipopt.mu_init": 1e-8,  # the warm start is feasible and close: a small barrier keeps it
    "ipopt.bound_push": 1e-6,
    "ipopt.bound_frac": 1e-6,
    # The dual step that minimises the dual infeasibility: 17 -> 14 iterations on the
    # 0.15 x 0.05 m case, the same count elsewhere.
    "ipopt.alpha_for_y": "min-dual-infeas",
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.max_iter": MAX_ITER,
    "ipopt.max_wall_time": MAX_WALL_TIME,
    "print_time": False,
}


@dataclass(frozen=True)
class ParamLayout:
    n_nodes: int
    n_zmp: int
    n_slots: int
    n_lin: int
    n_move: int = 0  # movable ZMP nodes (see MOVABLE)
    n_motion: int = 0
    n_jmove: int = 0  # movable joint samples (see MOVABLE_JOINTS)

    def sizes(self) -> list[int]:
        n, z, m = self.n_nodes, self.n_zmp, self.n_move
        fixed = [9 * n, 9 * n, 9 * n, z, z, z, 3, self.n_slots, 2 * n, 27 * self.n_lin]
        j = self.n_jmove
        return [*fixed, 27 * m, m, m, 3 * m * self.n_motion, 9 * j, j * self.n_motion]

    @property
    def n(self) -> int:
        return int(sum(self.sizes()))

    def pack(self, *parts: Any) -> np.ndarray:
        out = np.concatenate([np.asarray(p, float).reshape(-1, order="F") for p in parts])
        assert out.size == self.n
        return out

    def split(self, p: Any) -> list[Any]:
        out, k = [], 0
        for s in self.sizes():
            out.append(p[k : k + s])
            k += s
        return out


class BestIterate(IterationCallback):
    """Ipopt iteration callback keeping the least-violating iterate (then lowest cost)."""

    def __init__(self, nx: int, ng: int, lbg: np.ndarray, ubg: np.ndarray) -> None:
        IterationCallback.__init__(self, nx, ng)
        self.lbg, self.ubg = lbg, ubg
        self.reset()
        self.construct("best_iterate", {})

    def reset(self, deadline: float = math.inf) -> None:
        self.best_x: np.ndarray | None = None
        self.best_key = (math.inf, math.inf)
        self.iterations = 0
        self.arm(deadline)
        self.timed_out = False

    def eval(self, arg: Any) -> Any:
        self.iterations += 1
        key = (round(self.violation(arg, self.lbg, self.ubg), 9), float(arg[1]))
        if key < self.best_key:
            self.best_key = key
            self.best_x = np.asarray(arg[0]).reshape(-1).copy()
        if self.out_of_time():
            self.timed_out = True
            return [1]  # non-zero: Ipopt stops (User_Requested_Stop)
        return [0]


@dataclass
class Formulation:
    """A built NLP: solver, layouts, bounds, and the helpers to evaluate its parts."""

    robot: RobotModel
    window: Window
    grid: Grid
    layout: Layout
    params: ParamLayout
    solver: ca.Function
    best: BestIterate
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    geometry: ca.Function
    zmp_gradient: ca.Function  # (y[k-1], y[k], y[k+1]) -> (ZMP, its gradient (27,))
    swing_mask: np.ndarray  # (2, n_nodes) the leg swings at the node
    row_names: list  # (group, count) in row order
    build_time: float  # s
    lock: threading.Lock = field(default_factory=threading.Lock)
    prep_time: float = 0.0  # s, the last request's data preparation (budget estimate)

    @property
    def n_g(self) -> int:
        return int(self.lbg.size)

    def row_slice(self, name: str) -> slice:
        """The rows of group ``name`` (a group added once)."""
        k = 0
        for nm, n in self.row_names:
            if nm == name:
                return slice(k, k + n)
            k += n
        raise KeyError(name)

    def violations(self, g: np.ndarray) -> dict[str, float]:
        """Largest violation per row group (m or rad) of constraint values g."""
        v = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0)
        out: dict[str, float] = {}
        k = 0
        for name, n in self.row_names:
            out[name] = max(out.get(name, 0.0), float(v[k : k + n].max(initial=0.0)))
            k += n
        return out


@dataclass(frozen=True)
class Lifting:
    """The correction at the samples the rows read, as variables tied to the control
    points by linear equality rows ``V = matrix @ x_motion``: one per sample and
    coordinate whose correction is not identically 0 there (a stance foot's is)."""

    samples: np.ndarray  # int, sorted sample indices (from the window start)
    coord: np.ndarray  # int per lifted variable: its coordinate (0..8)
    pos: np.ndarray  # int per lifted variable: its index into ``samples``
    matrix: csc_matrix  # (n, n_motion): the basis rows of the free control points

    @property
    def n(self) -> int:
        return int(self.coord.size)

    def at(self, k: np.ndarray) -> list[int]:
        """Columns of the (9, n_samples) correction for sample indices k."""
        return np.searchsorted(self.samples, k).tolist()

    def scatter(self) -> csc_matrix:
        """(9 n_samples, n) 0/1: the column-major (9, n_samples) correction from V."""
        rows = self.coord + 9 * self.pos
        ones = np.ones(self.n)
        return csc_matrix((ones, (rows, np.arange(self.n))), shape=(9 * self.samples.size, self.n))


def lifting(grid: Grid, layout: Layout) -> Lifting:
    z = grid.nodes[grid.zmp]
    ks = np.unique(np.concatenate([grid.nodes, z - 1, z + 1]))
    B = grid.basis(ks * grid.sample_time)
    B[np.abs(B) < 1e-14] = 0.0
    blocks, coord, pos = [], [], []
    offsets = layout.offsets()
    for c, (free, off) in enumerate(zip(layout.free, offsets, strict=True)):
        Bc = np.zeros((ks.size, layout.n_motion))
        Bc[:, off + np.arange(free.size)] = B[:, free]
        nz = np.flatnonzero(np.any(Bc != 0.0, axis=1))
        blocks.append(Bc[nz])
        coord.append(np.full(nz.size, c))
        pos.append(nz)
    order = np.lexsort((np.concatenate(coord), np.concatenate(pos)))  # sample-major
    M = np.concatenate(blocks)[order]
    return Lifting(ks, np.concatenate(coord)[order], np.concatenate(pos)[order], csc_matrix(M))


def build(robot: RobotModel, window: Window, opts: GridOptions, sample_time: float) -> Formulation:
    t_start = time.perf_counter()
    grid = grid_for(window, sample_time, opts)
    layout = layout_for(window, grid, tuple(len(p) for p in part_points(robot)[:3]))
    n, nc = grid.nodes.size, grid.n_ctrl
    z = np.flatnonzero(grid.zmp)
    lin = lin_samples(grid)
    lift = lifting(grid, layout)
    nm, nj = MOVABLE, MOVABLE_JOINTS
    layout = replace(layout, n_lift=(lift.n if LIFT else 0) + 27 * nm + 9 * nj)
    pl = ParamLayout(n, z.size, len(layout.slots), lin.size, nm, layout.n_motion, nj)
    X = ca.SX.sym("x", layout.n_x)
    P = ca.SX.sym("p", pl.n)
    ym, y0, yp, zref, low, high, box, delta, floor, jac, ymove, lowm, highm, bmove, yj, bj = (
        pl.split(P)
    )
    S = layout.scatter()
    xm = X[: layout.n_motion]
    C = ca.reshape(ca.mtimes(ca.DM(csc_matrix(S)), xm), nc, 9)
    # The correction at the samples the rows read: lifted variables (9, n_samples used).
    lifted = X[layout.lift_slice]
    V = lifted[: lift.n] if LIFT else ca.mtimes(ca.DM(lift.matrix), xm)
    n_l = lifted.numel()
    Vm = lifted[n_l - 27 * nm - 9 * nj : n_l - 9 * nj]  # movable nodes' samples, 9 each
    Vj = lifted[n_l - 9 * nj :]  # movable joint samples, 9 each
    D = ca.reshape(ca.mtimes(ca.DM(lift.scatter()), V), 9, lift.samples.size)
    zn = grid.nodes[z]
    Y = [ca.reshape(yy, 9, n) for yy in (ym, y0, yp)]
    Yz = [Y[c][:, z.tolist()] + D[:, lift.at(zn + d)] for c, d in enumerate((-1, 0, 1))]
    Y1 = Y[1] + D[:, lift.at(grid.nodes)]
    zf = zmp_function(robot, sample_time).map(z.size)
    num, den = zf(*Yz)
    geo = geometry_function(robot)
    px, pz, joints, soles = geo.map(n)(Y1)
    rows = Rows([], [], [])
    zmp_rows(num, den, low.T, high.T, rows)
    if nm:
        # Movable ZMP nodes: the correction at their samples from per-request basis rows.
        Ym = ca.reshape(ymove, 9, 3 * nm) + ca.reshape(Vm, 9, 3 * nm)
        num_m, den_m = zmp_function(robot, sample_time).map(nm)(
            *(Ym[:, [3 * i + c for i in range(nm)]] for c in range(3))
        )
        zmp_rows(num_m, den_m, lowm.T, highm.T, rows, " movable")
    joint_rows(joints, rows)
    if nj:
        _, _, jm, _ = geo.map(nj)(ca.reshape(yj, 9, nj) + ca.reshape(Vj, 9, nj))
        rows.add(ca.vertcat(*[jm[i // 2, i] for i in range(nj)]), -ca.inf, ca.inf, "joint movable")
    t = grid.node_t
    swing_mask = np.stack([swinging(window, leg, t) for leg in (0, 1)])
    floor_rows(soles, ca.reshape(floor, 2, n), swing_mask, rows)
    sep = ca.reshape(X[layout.sep_slice], 3, len(layout.slots)).T
    clearance_rows(robot, px, pz, layout.slots, sep, box, delta, rows)
    jac = ca.reshape(jac, 27, lin.size)
    T = sample_time
    lin_rows = 0
    for c, dk in enumerate((-1, 0, 1)):
        dc = ca.mtimes(ca.DM(_sparse(grid.basis((lin + dk) * T))), C).T  # (9, n_lin)
        lin_rows = lin_rows + ca.sum1(jac[9 * c : 9 * c + 9, :] * dc)
    rows.add(lin_rows, 0.0, 0.0, "zmp linearised")
    if LIFT:
        rows.add(V - ca.mtimes(ca.DM(lift.matrix), xm), 0.0, 0.0, "lift")
    if nm:
        rows.add(Vm - _basis_rows(layout, bmove, xm, 3 * nm), 0.0, 0.0, "lift movable")
    if nj:
        rows.add(Vj - _basis_rows(layout, bj, xm, nj), 0.0, 0.0, "lift joint movable")
    g = ca.vertcat(*rows.g)
    lbg, ubg = np.concatenate(rows.lb), np.concatenate(rows.ub)
    H = costs.quadratic_cost(grid, S, window.duration)
    f = ca.bilin(ca.DM(_sparse(H)), xm, xm) + costs.zmp_cost(
        num.T, den.T, zref, grid.weight[grid.zmp], window.duration
    )
    lbx = np.full(layout.n_x, -np.inf)
    ubx = np.full(layout.n_x, np.inf)
    lbx[layout.sep_slice] = np.tile([-1.0, 0.0, -np.inf], len(layout.slots))
    ubx[layout.sep_slice] = np.tile([1.0, 1.0, np.inf], len(layout.slots))
    best = BestIterate(layout.n_x, lbg.size, lbg, ubg)
    opts_ = dict(IPOPT_OPTIONS)
    opts_["iteration_callback"] = best
    if HESS_CSE:
        opts_["hess_lag"] = hessian_of_lagrangian(X, P, f, g)
    solver = ca.nlpsol("refine", "ipopt", {"x": X, "p": P, "f": f, "g": g}, opts_)
    return Formulation(
        robot,
        window,
        grid,
        layout,
        pl,
        solver,
        best,
        lbx,
        ubx,
        lbg,
        ubg,
        geo,
        zmp_gradient(robot, sample_time),
        swing_mask,
        rows.names,
        time.perf_counter() - t_start,
    )


def hessian_of_lagrangian(x: Any, p: Any, f: Any, g: Any) -> ca.Function:
    """The exact Hessian of the Lagrangian (upper triangle), as nlpsol would build it,
    with common subexpressions eliminated (its own would not)."""
    lam_f = ca.SX.sym("lam_f")
    lam_g = ca.SX.sym("lam_g", g.numel())
    h = ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0])
    return ca.Function(
        "nlp_hess_l",
        [x, p, lam_f, lam_g],
        [h],
        ["x", "p", "lam_f", "lam_g"],
        ["triu_hess_gamma_x_x"],
        {"cse": True},
    )


def _basis_rows(layout: Layout, b: Any, xm: Any, m: int) -> Any:
    """The correction (9 m, column-major) at m samples whose basis rows over the free
    control points are the parameters ``b`` (n_motion x m, column-major)."""
    offs = [*layout.offsets(), layout.n_motion]
    bm = ca.reshape(b, layout.n_motion, m)
    dm = [
        ca.sum1(bm[offs[c] : offs[c + 1], :] * ca.repmat(xm[offs[c] : offs[c + 1]], 1, m))
        if offs[c + 1] > offs[c]
        else ca.SX.zeros(1, m)
        for c in range(9)
    ]
    return ca.vec(ca.vertcat(*dm))


def zmp_gradient(robot: RobotModel, sample_time: float) -> ca.Function:
    """(y[k-1], y[k], y[k+1]) -> the ZMP p = N / F_z (m) and its gradient (27,)."""
    ys = [ca.SX.sym(n, 9) for n in ("y_before", "y", "y_after")]
    num, den = zmp_function(robot, sample_time)(*ys)
    p = num / den
    return ca.Function("zmp_gradient", ys, [p, ca.gradient(p, ca.vertcat(*ys))])


def lin_samples(grid: Grid) -> np.ndarray:
    """Samples of the window (ends excluded) with a linearised ZMP row: all but the ZMP
    nodes."""
    k = np.arange(1, grid.n_samples - 1)
    if not LINEARISED:
        return k[:0]
    return k[~np.isin(k, grid.nodes[grid.zmp])]


def _sparse(a: np.ndarray) -> csc_matrix:
    return csc_matrix(np.where(np.abs(a) < 1e-14, 0.0, a))


# Formulations by structure, least recently used first. Bounded: each costs 50-500 MB (the
# longest valid window at 2 ms samples: 0.34 GB and a 16 s build), and step times and
# sample times are the client's to choose, so an unbounded cache let requests grow a
# worker without limit.
_CACHE: OrderedDict[Any, Formulation] = OrderedDict()
_CACHE_SIZE = 2
_CACHE_LOCK = threading.Lock()


def formulation_for(
    robot: RobotModel, window: Window, opts: GridOptions, sample_time: float
) -> tuple[Formulation, bool]:
    """The cached formulation for this structure; True when it was built by this call."""
    key = (robot, window.structure(), opts, sample_time)
    with _CACHE_LOCK:
        f = _CACHE.get(key)
        if f is not None:
            _CACHE.move_to_end(key)
            return f, False
        f = build(robot, window, opts, sample_time)
        _CACHE[key] = f
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
        return f, True
