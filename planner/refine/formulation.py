"""The step-over NLP assembled, and its Ipopt solver built once per structure.

Everything that changes from one request to the next — the analytic plan's motion it
stays close to, the end conditions, footholds, support regions, ZMP reference, safety
boundary, bounds μ, ε and δ — is a *parameter*; the structure depends only on the robot
model and the window's phase pattern (durations and intervals per phase), which all
step-over plans with the same step times share. So a worker builds the solver once
(:func:`formulation_for`, cached) and every later request only solves.

Formulation choices (measured on this machine, see bench/refine.py and the README):
one SX graph (the node function inlined at every evaluation time), exact Hessian of the
Lagrangian, Ipopt with MUMPS; no code generation (gcc time far above any gain).

Parameter vector, in order: base control points (n_ctrl x 9, column-major: the fixed
ones; free positions are ignored), the plan's coordinates at the evaluation times
(9 x n_eval, column-major), then per evaluation time the ZMP reference, support lower
and upper ends, margin μ and error bound ε, then the safety boundary (x0, x1, top), then
δ per clearance slot, then the foothold x of each leg at each evaluation time (2 x n_eval,
column-major; read where the leg bears weight), then the 12 joint bounds (low, high of hip,
knee, ankle of the first leg, then of the second).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from planner.refine import costs
from planner.refine.constraints import (
    FLOOR_END,
    FLOOR_MARGIN,
    NodeData,
    Rows,
    clearance_rows,
    joint_rows,
    node_function,
    node_rows,
)
from planner.refine.grid import DEGREE, Grid, GridOptions, Window, grid_for
from planner.refine.variables import Layout, layout_for, swinging
from planner.robot import RobotModel

# How the ZMP rows get link accelerations: "second_differences" of the spline at t ± T
# (the plan's own scheme; measured: with "analytic" derivatives the plan's 5 ms ZMP was
# up to 7 mm off the NLP's at the straddle's support switches), or "analytic".
ZMP_ACCELERATIONS = "second_differences"
# s: every sample this close to a double support gets the ZMP rows too (the ZMP moves
# fastest there; with 0.05 s the largest 5 ms error sat 0.1 s from the straddle, measured)
ZMP_NEAR_DS = 0.15
EXPAND = True
MAX_ITER = 300  # Ipopt iterations: a safety net, the wall-time limit is the real budget
MAX_WALL_TIME = 60.0  # s, absolute cap; a request's own budget is the callback's deadline
IPOPT_OPTIONS: dict[str, Any] = {
    "ipopt.linear_solver": "mumps",  # shipped with the wheel; never an HSL solver
    "ipopt.hessian_approximation": "exact",
    "ipopt.tol": 1e-6,
    "ipopt.constr_viol_tol": 1e-6,  # m (rows are in metres): far below the margins
    "ipopt.acceptable_tol": 1e-4,
    "ipopt.acceptable_constr_viol_tol": 1e-6,
    "ipopt.acceptable_iter": 5,
    "ipopt.mu_init": 1e-3,  # the warm start is close: a small barrier keeps it
    "ipopt.bound_push": 1e-6,
    "ipopt.bound_frac": 1e-6,
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.max_iter": MAX_ITER,
    "ipopt.max_wall_time": MAX_WALL_TIME,
    "print_time": False,
}


@dataclass(frozen=True)
class ParamLayout:
    n_ctrl: int
    n_eval: int
    n_slots: int

    def sizes(self) -> list[int]:
        e = self.n_eval
        return [self.n_ctrl * 9, 9 * e, e, e, e, e, e, 3, self.n_slots, 2 * e, 12]

    @property
    def n(self) -> int:
        return int(sum(self.sizes()))

    def pack(
        self,
        base: np.ndarray,
        q_ref: np.ndarray,
        zref: np.ndarray,
        lo: np.ndarray,
        hi: np.ndarray,
        margin: np.ndarray,
        err: np.ndarray,
        box: tuple[float, float, float],
        delta: np.ndarray,
        foothold: np.ndarray,
        joint_limits: np.ndarray,
    ) -> np.ndarray:
        parts = [
            np.asarray(base, float).reshape(-1, order="F"),
            np.asarray(q_ref, float).reshape(-1, order="F"),
            zref,
            lo,
            hi,
            margin,
            err,
            np.asarray(box, float),
            delta,
            np.asarray(foothold, float).reshape(-1, order="F"),
            joint_limits,
        ]
        out = np.concatenate([np.asarray(p, float).reshape(-1) for p in parts])
        assert out.size == self.n
        return out

    def split(self, p: ca.SX) -> list[ca.SX]:
        out, k = [], 0
        for s in self.sizes():
            out.append(p[k : k + s])
            k += s
        return out


class BestIterate(ca.Callback):
    """Ipopt iteration callback keeping the least-violating iterate (then lowest cost)."""

    def __init__(self, nx: int, ng: int, lbg: np.ndarray, ubg: np.ndarray) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng = nx, ng
        self.lbg, self.ubg = lbg, ubg
        self.reset()
        self.construct("best_iterate", {})

    def reset(self, deadline: float = math.inf) -> None:
        self.best_x: np.ndarray | None = None
        self.best_key = (math.inf, math.inf)
        self.iterations = 0
        self.deadline = deadline  # time.perf_counter() value; past it Ipopt is stopped
        self.timed_out = False
        self.last: float | None = None  # time of the previous callback

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg: Any) -> Any:
        self.iterations += 1
        g = np.asarray(arg[2]).reshape(-1)
        viol = float(np.max(np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0), initial=0))
        key = (round(viol, 9), float(arg[1]))
        if key < self.best_key:
            self.best_key = key
            self.best_x = np.asarray(arg[0]).reshape(-1).copy()
        now = time.perf_counter()
        # Stop when the next iteration, as long as the last one, would end past the
        # deadline: the budget is then kept instead of overrun by one iteration.
        step = now - self.last if self.last is not None else 0.0
        self.last = now
        if now + step > self.deadline:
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
    node: ca.Function
    row_names: list  # (group, count) in row order
    build_time: float  # s
    lock: threading.Lock = field(default_factory=threading.Lock)
    prep_time: float = 0.0  # s, the last request's data preparation (budget estimate)

    @property
    def n_g(self) -> int:
        return int(self.lbg.size)

    def violations(self, g: np.ndarray) -> dict[str, float]:
        """Largest violation per row group (m or rad) of constraint values g."""
        v = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0)
        out: dict[str, float] = {}
        k = 0
        for name, n in self.row_names:
            out[name] = max(out.get(name, 0.0), float(v[k : k + n].max(initial=0.0)))
            k += n
        return out


def build(
    robot: RobotModel, window: Window, opts: GridOptions, sample_time: float | None
) -> Formulation:
    t_start = time.perf_counter()
    grid = grid_for(window, sample_time, ZMP_NEAR_DS)
    layout = layout_for(window, grid)
    e = grid.eval_t
    pl = ParamLayout(grid.n_ctrl, e.size, len(layout.slots))
    X = ca.SX.sym("x", layout.n_x)
    P = ca.SX.sym("p", pl.n)
    base, q_ref, zref, lo, hi, margin, err, box, delta, foothold, limits = pl.split(P)
    base = ca.reshape(base, grid.n_ctrl, 9)
    q_ref = ca.reshape(q_ref, 9, e.size)
    # Control points: fixed ones from the parameters, free ones scattered from X.
    fixed = np.ones((grid.n_ctrl, 9))
    rows_i, cols_i = [], []
    for k, (free, off) in enumerate(zip(layout.free, layout.offsets(), strict=True)):
        fixed[free, k] = 0.0
        rows_i += list(free + k * grid.n_ctrl)
        cols_i += list(range(off, off + len(free)))
    from scipy.sparse import csc_matrix

    S = csc_matrix(
        (np.ones(len(rows_i)), (rows_i, cols_i)), shape=(9 * grid.n_ctrl, layout.n_motion)
    )
    C = base * ca.DM(fixed) + ca.reshape(ca.mtimes(ca.DM(S), X[: layout.n_motion]), grid.n_ctrl, 9)
    Q = [ca.mtimes(ca.DM(_sparse(grid.basis(e, d))), C).T for d in range(3)]
    if sample_time is not None:  # second differences: q at t − T and t + T instead
        Q[1:] = [
            ca.mtimes(ca.DM(_sparse(grid.basis(e + dt, 0, extrapolate=True))), C).T
            for dt in (-sample_time, sample_time)
        ]
    rows = Rows([], [], [])
    mids = 0.5 * (grid.breaks[1:] + grid.breaks[:-1])
    jerk = ca.mtimes(ca.DM(_sparse(grid.basis(mids, 3))), C)  # at interval midpoints
    node = node_function(robot, sample_time)
    outs = node.map(e.size)(*Q)
    out = dict(zip(node.name_out(), outs, strict=True))
    data = NodeData(lo, hi, margin, zref, err, box, delta, ca.reshape(foothold, 2, e.size))
    prim = grid.primary
    swing_mask = np.stack([prim & swinging(window, leg, e) for leg in (0, 1)])
    on_break = np.isin(e, grid.breaks)
    stance_mask = np.stack([on_break & ~swinging(window, leg, e) for leg in (0, 1)])
    slip_mask = np.stack([prim & ~on_break & ~swinging(window, leg, e) for leg in (0, 1)])
    node_rows(robot, out, data, swing_mask, stance_mask, slip_mask, floor_margins(window, e), rows)
    joint_rows(robot, C, np.arange(DEGREE, grid.n_ctrl - DEGREE), limits, rows)
    sep = ca.reshape(X[layout.sep_slice], 3, len(layout.slots)).T
    clearance_rows(robot, out, layout.slots, sep, data, rows)
    g = ca.vertcat(*rows.g)
    lbg, ubg = np.concatenate(rows.lb), np.concatenate(rows.ub)
    h = np.diff(grid.breaks) / window.duration
    f = costs.cost(Q[0], q_ref, out["num"].T, out["den"].T, zref, jerk, h)
    lbx = np.full(layout.n_x, -np.inf)
    ubx = np.full(layout.n_x, np.inf)
    lbx[layout.sep_slice] = np.tile([-1.0, 0.0, -np.inf], len(layout.slots))
    ubx[layout.sep_slice] = np.tile([1.0, 1.0, np.inf], len(layout.slots))
    best = BestIterate(layout.n_x, lbg.size, lbg, ubg)
    opts_ = dict(IPOPT_OPTIONS)
    opts_["iteration_callback"] = best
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
        node,
        rows.names,
        time.perf_counter() - t_start,
    )


def floor_margins(window: Window, e: np.ndarray) -> np.ndarray:
    """(2, n_eval) floor margin of each leg's swing sole at the evaluation times."""
    out = np.zeros((2, e.size))
    for p in window.phases:
        if p.swing is not None:
            away = (e > p.start + FLOOR_END) & (e < p.end - FLOOR_END)
            out[p.swing, away] = FLOOR_MARGIN
    return out


def _sparse(a: np.ndarray):
    from scipy.sparse import csc_matrix

    a = np.where(np.abs(a) < 1e-14, 0.0, a)
    return csc_matrix(a)


_CACHE: dict[Any, Formulation] = {}
_CACHE_LOCK = threading.Lock()


def formulation_for(
    robot: RobotModel, window: Window, opts: GridOptions, sample_time: float
) -> tuple[Formulation, bool]:
    """The cached formulation for this structure; True when it was built by this call."""
    T = sample_time if ZMP_ACCELERATIONS == "second_differences" else None
    key = (robot, window.structure(), opts, T)
    with _CACHE_LOCK:
        f = _CACHE.get(key)
        if f is not None:
            return f, False
        f = build(robot, window, opts, T)
        _CACHE[key] = f
        return f, True
