"""The executable-motion NLP assembled from node blocks, with derivatives taken per node.

Decision vector: the free control points of the correction spline (see
:mod:`planner.optimisation.grid`), then the *lifted* corrections — the correction of every
coordinate that can move at every sample a row reads, tied to the control points by
linear equality rows V = L c. A node block then reads only its own samples' variables.

Parameters: the chain's coordinates at the samples the rows read, each block's per-node
parameters, and r, the robot's numbers (:func:`planner.optimisation.rows.numbers`): one
built formulation per sample time, options and phase structure serves every robot.

Derivatives (issue 26): the node functions of :mod:`planner.optimisation.kernels` (each
block's rows, their Jacobian and the Hessian of the Lagrangian at one node, compiled C)
mapped over the nodes, and scattered into the NLP's sparse gradient, Jacobian and upper
triangle of the Hessian by constant index maps (:class:`Scatter`; a Hessian entry that
several nodes share is their sum, one sparse product), given to Ipopt as ``grad_f``,
``jac_g`` and ``hess_lag``. They equal CasADi's own derivatives of the same NLP to
1e-16 relative (tests/test_nlp.py), and a request gives the same bits every time. Building
a formulation this way takes 0.15-0.25 s and a few MB; the one SX graph it replaces (every
node's rows inlined, CasADi's derivatives of the whole) took 9-14 s and 0.4 GB, its
Hessian alone 3.0 M instructions (docs/decisions.md).

Ipopt with MUMPS; the built solvers are called for every request; the paper's case takes
9 iterations from the low swings. They stop at the request's deadline, at their iteration
limits, on a stall or once their rows are met, through an iteration callback.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy.sparse import csc_matrix

from planner.chain.footholds import Gait
from planner.optimisation.callback import IterationCallback
from planner.optimisation.grid import (
    ExecOptions,
    Nodes,
    Spline,
    free_points,
    nodes_for,
    spline_for,
    swinging,
)
from planner.optimisation.kernels import Kernel, Kernels, kernels
from planner.optimisation.rows import JOINTS, N_NUMBERS, N_POINTS, numbers
from planner.optimisation.window import Window, WindowOptions, canonical, window_for
from planner.robot.model import RobotModel

IPOPT: dict[str, Any] = {
    "ipopt.linear_solver": "mumps",  # shipped with the wheel; never an HSL solver
    "ipopt.mumps_pivot_order": 0,
    "ipopt.tol": 1e-5,
    "ipopt.constr_viol_tol": 1e-6,
    # What the plan needs is a motion that meets every row (the checks then decide), not
    # the optimum: once the iterates meet the rows, with a small barrier and a cost that
    # has settled, stop. Without this, Ipopt ran on for 100-300 iterations of tiny steps
    # with every row already met on some cases (the cost's optimality is a preference).
    "ipopt.acceptable_tol": 1e8,
    "ipopt.acceptable_dual_inf_tol": 1e10,
    "ipopt.acceptable_constr_viol_tol": 1e-6,
    "ipopt.acceptable_compl_inf_tol": 1e2,
    "ipopt.acceptable_obj_change_tol": 1e-2,
    "ipopt.acceptable_iter": 3,
    "ipopt.print_level": 5 if __import__("os").environ.get("EXEC_DEBUG") else 0,
    "ipopt.sb": "yes",
    "print_time": False,
}


# A solve is stopped as stalled when, past STALL_AFTER iterations, its rows are still
# broken by more than STALL_FLOOR (their own units: m, rad, shares, m²) and its last
# STALL_WINDOW iterations did not halve the least violation of those before. On the grid
# every solve that ended executable met its rows by its 70th iteration (0.25 x 0.05 m's
# kinematic solve: 1.7 at 20, 0.03 at 40, met at 60); the refused straddles' solves sat
# on a plateau (0.30 x 0.05 m's first: 0.32 at 20 iterations, 0.30 at 40 and 60) or
# rose again (0.05 x 0.30 m: 0.008 at 60, 0.15 at 91) until the deadline, and the next
# straddle had only what they left. A window of 30 after 40 iterations also stopped
# 0.30 x 0.05 m's short straddle, which then converged given 40 after 50.
STALL_AFTER = 50
STALL_WINDOW = 40
STALL_FLOOR = 1e-2
# A solve past its iteration limit goes on, for its grace (Deadline.watch), while its
# largest row violation is below GRACE_FLOOR (the rows as good as met: what is left is
# the cost, and the next rounds' samples between nodes).
GRACE_FLOOR = 1e-3
# A solve asked to stop once met (Deadline.watch's ``met_stop``: how many iterations, from
# planner.pipeline.attempts.MET_ITERATIONS) ends after its largest row violation has stayed at
# most MET_FLOOR for that many iterations.
MET_FLOOR = 1e-5


class Deadline(IterationCallback):
    """Ipopt's iteration callback: stops a solve when the next iteration would end past
    the deadline armed before it (:meth:`IterationCallback.arm`), after the iterations
    it may take (:meth:`watch`; ``capped`` says so afterwards), when it stalls far from
    its rows (``stalled``), or, asked to, once it has met them for a few iterations
    (``met``)."""

    def __init__(self, n_x: int, n_g: int) -> None:
        IterationCallback.__init__(self, n_x, n_g)
        self.bounds: tuple[np.ndarray, np.ndarray] | None = None
        self.history: list[float] = []  # the largest row violation after each iteration
        self.stalled = False
        self.iterations = 0  # callbacks in this solve (iteration 0 included)
        self.limit = math.inf  # iterations this solve may take
        self.grace = 0.0  # iterations more while its rows are met (GRACE_FLOOR)
        self.capped = False
        self.met_stop: int | None = None  # iterations with the rows met that end the solve
        self.met_floor = MET_FLOOR  # the largest violation of rows met
        self.give_up: float | None = None  # a start violating a row by more stops the solve
        self.met = False
        self.construct("executable_deadline", {})

    def watch(
        self,
        lbg: np.ndarray | None,
        ubg: np.ndarray | None,
        limit: float = math.inf,
        grace: float = 0.0,
        met_stop: int | None = None,
        met_floor: float = MET_FLOOR,
        give_up: float | None = None,
    ) -> None:
        """Before a solve (after :meth:`arm`): its row bounds, for the stall test (None:
        no stall test), the iterations it may take, its ``grace``: iterations more that
        it may take while its rows are as good as met (GRACE_FLOOR; needs bounds), and
        ``met_stop``: stop once the rows have been met (MET_FLOOR) for that many
        iterations (None: never; needs bounds), "met" meaning a largest violation of at most
        ``met_floor``; ``give_up``: stop at once (``stalled``) where the start itself
        violates a row by more (None: never)."""
        self.bounds = None if lbg is None or ubg is None else (lbg, ubg)
        self.history, self.stalled = [], False
        self.iterations, self.limit, self.grace, self.capped = 0, limit, grace, False
        self.met_stop, self.met, self.met_floor = met_stop, False, met_floor
        self.give_up = give_up

    def eval(self, arg: Any) -> Any:
        if self.out_of_time():
            return [1]
        # Ipopt calls back after its iteration 0 (the start) and after every iteration.
        viol = None if self.bounds is None else self.violation(arg, *self.bounds)
        graced = viol is not None and viol <= GRACE_FLOOR
        self.capped = self.iterations >= self.limit + (self.grace if graced else 0.0)
        self.iterations += 1
        if self.capped:
            return [1]
        if viol is not None:
            self.history.append(viol)
            far = self.give_up is not None and len(self.history) == 1 and viol > self.give_up
            self.stalled = far or is_stalled(self.history)
            k = self.met_stop
            if k is not None and len(self.history) >= k:
                self.met = max(self.history[-k:]) <= self.met_floor
        return [1 if self.stalled or self.met else 0]


def is_stalled(history: list[float]) -> bool:
    """The stall test on the largest row violation after each iteration (see STALL_AFTER)."""
    n = len(history)
    if n <= STALL_AFTER or history[-1] <= STALL_FLOOR:
        return False
    return min(history[n - STALL_WINDOW :]) > 0.5 * min(history[: n - STALL_WINDOW])


# Ipopt's warm start (the rounds after the first): the previous solution's multipliers,
# and the iterate pushed off its bounds as little as its slacks need.
WARM_START: dict[str, Any] = {
    "warm_start_init_point": "yes",
    "warm_start_bound_push": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
}


# Ipopt's first barrier parameter from a start near a solution (an atlas's warm start, a
# node's carried plan; its default: 0.1). From such a start that needed a few iterations
# more, the first barrier pushed the motion off its active rows as from a cold start
# (SETTLED: the feet thrown up), and the stop once the rows are met kept it there: on four
# obstacles between HRP-2's atlas nodes the trailing sole passed 0.30-0.35 m over the
# boundary at 0.1, 0.16-0.22 m at 1e-2, 0.06-0.08 m (the plans' own, without the atlas)
# at 1e-3, in 5-10 iterations each.
ATLAS_MU = 1e-3


# The settled solvers (every solve from the low swings): the acceptable point only once
# the cost changes by less than 0.1 % an iteration (IPOPT's 1 %), and the cost weighted
# 100x against the barrier. From the low swings Ipopt's first iterates meet every row
# with the feet thrown up (the paper's case: soles 12 / 32 cm over the boundary at
# iteration 6): at the first barrier (mu 0.1) the log terms of some 5 000 clearance and
# floor rows outweigh a cost of about 1, and they grow as a leg nears the boundary, so
# the iterates are pushed away from it, the feet up; the cost then brings them down. At
# 1 % the stop came first on 4 of 10 grid obstacles (10-14 iterations, soles 0.29-0.42 m
# over the boundary); at 0.1 % all four came down to 1-2 cm in 32-39. With the cost
# x100 the early iterates stay low: the same motions in 19-28 iterations (the paper's
# case 32 -> 23, 0.10 x 0.20 m 98 -> 70), nothing lost on the grid (docs/decisions.md).
SETTLED: dict[str, Any] = {"acceptable_obj_change_tol": 1e-3, "obj_scaling_factor": 100.0}


@dataclass(frozen=True)
class Block:
    """One kind of row, at its nodes: rows ``labels`` per node, node-major in g."""

    name: str
    kernel: Kernel  # its node functions (z, p, r) -> (rows, cost) and their derivatives
    samples: np.ndarray  # (n_nodes, n_in // 9) int: window samples each node reads
    row0: int  # first row in g

    @property
    def labels(self) -> tuple[str, ...]:
        return self.kernel.labels

    @property
    def fun(self) -> ca.Function:
        return self.kernel.rows

    @property
    def n_nodes(self) -> int:
        return int(self.samples.shape[0])

    @property
    def n_rows(self) -> int:
        return len(self.labels) * self.n_nodes


@dataclass
class Formulation:
    """A built executable-motion NLP: one per sample time, options and phase structure,
    for every robot (the robot's numbers are parameters: :meth:`numbers`)."""

    window: Window  # phases in window time, from t = 0 (optimisation.window.canonical)
    opts: ExecOptions
    T: float
    spline: Spline
    free: list[np.ndarray]
    nodes: Nodes
    used: np.ndarray  # int, window samples any row reads (columns of the plan parameter)
    n_c: int  # free control points (first in x)
    n_x: int
    lift: csc_matrix  # (n_x - n_c, n_c): the lifted corrections from the control points
    blocks: list[Block]
    n_g: int
    n_p: int
    solver: ca.Function  # Ipopt, called again for every request (see make_executable)
    warm_solver: ca.Function  # the same, started from given multipliers (later rounds)
    build_time: float  # s
    deadline: Deadline  # the solver's iteration callback (armed before each solve)
    # What the settled solvers are built from, on first use (settled_solver): the NLP,
    # and the warm solver's options (the derivative functions shared with the first)
    nlp: dict[str, Any]
    warm_options: dict[str, Any]
    settled: dict[bool, ca.Function] = field(default_factory=dict)
    atlas: dict[bool, ca.Function] = field(default_factory=dict)  # atlas_solver, once built
    # One solve at a time: the callback's deadline is the formulation's (the service's
    # workers are processes; threads share a worker's cache in the tests).
    lock: threading.Lock = field(default_factory=threading.Lock)

    def settled_solver(self, warm: bool) -> ca.Function:
        """The solver (cold or warm) whose cost weighs 100x and that stops only once the
        cost has settled (SETTLED), built on first use from the same derivative functions."""
        return self._variant(
            self.settled, "settled", warm, {f"ipopt.{k}": v for k, v in SETTLED.items()}
        )

    def atlas_solver(self, warm: bool) -> ca.Function:
        """The solver (cold or warm) whose first barrier is ATLAS_MU, built on first use
        from the same derivative functions: for a start near a solution already (an
        atlas's solved neighbours, planner.pipeline.warm; a node's carried plan,
        planner.sweep.node)."""
        return self._variant(self.atlas, "atlas", warm, {"ipopt.mu_init": ATLAS_MU})

    def _variant(
        self, built: dict[bool, ca.Function], name: str, warm: bool, extra: dict[str, Any]
    ) -> ca.Function:
        """The warm solver's options with ``extra`` (without the warm start's, cold)."""
        if warm not in built:
            opts = {**self.warm_options, **extra}
            if not warm:
                for k in WARM_START:
                    opts.pop(f"ipopt.{k}")
            built[warm] = ca.nlpsol(f"executable_{name}_{int(warm)}", "ipopt", self.nlp, opts)
        return built[warm]

    def block(self, name: str) -> Block:
        return next(b for b in self.blocks if b.name == name)

    def rows(self, name: str) -> slice:
        b = self.block(name)
        return slice(b.row0, b.row0 + b.n_rows)

    def bounds(self, robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
        """lbg, ubg: every row's bounds for ``robot`` (the limit rows' from its ranges)."""
        lo, hi = [], []
        for b in self.blocks:
            m = len(b.labels)
            if b.name == "limit":
                lb, ub = limit_bounds(robot, self.opts, list(b.labels))
            elif b.name == "clearance":
                lb, ub = np.full(m, self.opts.clearance), np.full(m, np.inf)
            else:
                lb, ub = np.full(m, self.opts.floor), np.full(m, np.inf)
            lo.append(np.tile(lb, b.n_nodes))
            hi.append(np.tile(ub, b.n_nodes))
        n_v = self.n_x - self.n_c  # the lift rows: V - L c = 0
        return np.concatenate([*lo, np.zeros(n_v)]), np.concatenate([*hi, np.zeros(n_v)])

    def numbers(self, robot: RobotModel) -> np.ndarray:
        """r, the robot's part of the parameters (planner.optimisation.rows.numbers)."""
        o = self.opts
        return numbers(robot, self.T, o.w_speed, o.w_lift, o.zmp_spacing)

    def correction(self, x: np.ndarray, t: np.ndarray) -> np.ndarray:
        """δ (len(t), 9) at local times t from the decision vector."""
        n = self.spline.n_ctrl
        ctrl = np.zeros((9, n))
        k = 0
        for c, f in enumerate(self.free):
            ctrl[c, f] = x[k : k + f.size]
            k += f.size
        return self.spline.basis(t) @ ctrl.T

    def violations(self, g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> dict[str, float]:
        """Largest violation per row kind (rad, m, share of a limit)."""
        v = np.maximum(np.maximum(lbg - g, g - ubg), 0.0)
        out: dict[str, float] = {}
        for b in self.blocks:
            vb = v[b.row0 : b.row0 + b.n_rows].reshape(b.n_nodes, len(b.labels))
            for i, name in enumerate(b.labels):
                out[name] = max(out.get(name, 0.0), float(vb[:, i].max(initial=0.0)))
        lift = v[self.blocks[-1].row0 + self.blocks[-1].n_rows :]
        out["lift"] = float(lift.max(initial=0.0))
        return out


def limit_bounds(
    robot: RobotModel, opts: ExecOptions, labels: list[str] | tuple[str, ...]
) -> tuple[Any, Any]:
    lo, hi = [], []
    jl = robot.joint_limits
    j = 0
    for name in labels:
        if name == "zmp":
            lo.append(0.0)
            hi.append(np.inf)
        elif name == "joint range":
            a, b = getattr(jl, JOINTS[j % 3])
            if JOINTS[j % 3] == "knee":
                a = max(a, robot.knee_min)
            lo.append(a + opts.range_margin)
            hi.append(b - opts.range_margin)
            j += 1
        elif name in ("joint speed", "joint torque"):
            lo.append(-opts.limit_share)
            hi.append(opts.limit_share)
        elif name == "reach":
            lu, ll = robot.thigh_length, robot.shank_length
            q = max(robot.knee_min, jl.knee[0]) + opts.range_margin
            lo.append(0.0)
            hi.append(lu * lu + ll * ll + 2 * lu * ll * np.cos(q))
    return np.array(lo), np.array(hi)


@dataclass(frozen=True)
class Scatter:
    """Where one block's node derivatives go in the NLP's: for the Jacobian, the global
    (row, column) of each kept node nonzero and its index among the block's; for the
    Hessian and the gradient, the same with duplicates summed (nodes share variables)."""

    jac: tuple[np.ndarray, np.ndarray, np.ndarray]  # rows, cols, source index
    hess: tuple[np.ndarray, np.ndarray, np.ndarray]  # upper triangle: rows <= cols
    grad: tuple[np.ndarray, np.ndarray]  # variable, source index


def scatter(kernel: Kernel, vidx: np.ndarray, row0: int) -> Scatter:
    """``vidx`` (nodes, n_in): the variable each node input is (-1: a parameter only)."""
    n_nodes, _ = vidx.shape
    m = len(kernel.labels)
    node = np.arange(n_nodes)[:, None]
    sp_j = kernel.jac.sparsity_out(1)
    jr, jc = (np.asarray(a) for a in sp_j.get_triplet())
    cols = vidx[:, jc]
    keep = cols >= 0
    rows = row0 + node * m + jr[None, :]
    src = node * jr.size + np.arange(jr.size)[None, :]
    sp_h = kernel.hess.sparsity_out(0)
    hr, hc = (np.asarray(a) for a in sp_h.get_triplet())
    va, vb = vidx[:, hr], vidx[:, hc]
    keep_h = (va >= 0) & (vb >= 0)
    h_src = node * hr.size + np.arange(hr.size)[None, :]
    sp_g = kernel.grad.sparsity_out(1) if kernel.has_cost else ca.Sparsity(vidx.shape[1], 1)
    gr = np.asarray(sp_g.get_triplet()[0], dtype=int)
    vg = vidx[:, gr]
    keep_g = vg >= 0
    g_src = node * gr.size + np.arange(gr.size)[None, :]
    return Scatter(
        (rows[keep], cols[keep], src[keep]),
        (np.minimum(va, vb)[keep_h], np.maximum(va, vb)[keep_h], h_src[keep_h]),
        (vg[keep_g], g_src[keep_g]),
    )


def _pattern(n_row: int, n_col: int, r: np.ndarray, c: np.ndarray) -> tuple[ca.Sparsity, Any]:
    """The sparsity of the entries (r, c) (duplicates merged) and, per entry, its nonzero."""
    key = c.astype(np.int64) * n_row + r
    uniq, where = np.unique(key, return_inverse=True)
    ur, uc = uniq % n_row, uniq // n_row
    colind = np.searchsorted(uc, np.arange(n_col + 1))
    return ca.Sparsity(n_row, n_col, colind.tolist(), ur.tolist()), where


def lifted(
    spl: Spline, free: list[np.ndarray], used: np.ndarray, T: float
) -> tuple[np.ndarray, csc_matrix]:
    """The lifted corrections: (9, used samples) the index into x of each coordinate's
    correction at each used sample where some free control point acts (-1: none), and L,
    the lift rows' matrix (V = L c)."""
    n_c = int(sum(f.size for f in free))
    B = spl.basis(used * T)
    var = np.full((9, used.size), -1)
    lift_r, lift_c, lift_v = [], [], []
    n_v = 0
    offs = np.concatenate([[0], np.cumsum([f.size for f in free])])
    for c, f in enumerate(free):
        Bc = B[:, f]
        for i in np.flatnonzero(np.any(np.abs(Bc) > 1e-14, axis=1)):
            var[c, i] = n_c + n_v
            nz = np.flatnonzero(np.abs(Bc[i]) > 1e-14)
            lift_r += [n_v] * nz.size
            lift_c += list(offs[c] + nz)
            lift_v += list(Bc[i, nz])
            n_v += 1
    return var, csc_matrix((lift_v, (lift_r, lift_c)), shape=(n_v, n_c))


@dataclass
class _Parts:
    """What the blocks contribute to the NLP, collected block by block (build)."""

    lam_f: Any  # MX symbols: the multipliers hess_lag takes
    lam_g: Any
    g: list[Any] = field(default_factory=list)
    cost: Any = 0
    jac: list[Any] = field(default_factory=list)  # per block, its nodes' Jacobian nonzeros
    hess: list[Any] = field(default_factory=list)
    grad: list[Any] = field(default_factory=list)
    cuts: list[Scatter] = field(default_factory=list)  # source indices over all blocks
    sources: tuple[int, int, int] = (0, 0, 0)  # Jacobian, Hessian, gradient nonzeros so far

    def add(self, kernel: Kernel, vidx: np.ndarray, row0: int, args: list[Any]) -> None:
        """One block at its nodes: ``args`` (Z, P, r) its inputs, a column per node."""
        n, m = vidx.shape[0], len(kernel.labels)
        shared = [False, False, True]  # r is the same at every node
        rows, cost = kernel.rows.map(n, shared, [False, True])(*args)
        self.g.append(ca.vec(rows))
        _, J = kernel.jac.map(n, shared, [False, False])(*args)
        lam = ca.reshape(self.lam_g[row0 : row0 + m * n], m, n)
        H = kernel.hess.map(n, [*shared, False, True], [False])(*args, lam, self.lam_f)
        self.jac.append(J.nz[:])
        self.hess.append(H.nz[:])
        gc = ca.MX(ca.Sparsity(vidx.shape[1], n))  # no cost: no gradient
        if kernel.has_cost:
            # (a block without a cost is left out of f: its rows are not computed for it)
            cost, gc = kernel.grad.map(n, shared, [True, False])(*args)
            self.cost = self.cost + cost
            self.grad.append(gc.nz[:])
        cut, (j0, h0, g0) = scatter(kernel, vidx, row0), self.sources
        self.cuts.append(
            Scatter(
                (cut.jac[0], cut.jac[1], cut.jac[2] + j0),
                (cut.hess[0], cut.hess[1], cut.hess[2] + h0),
                (cut.grad[0], cut.grad[1] + g0),
            )
        )
        self.sources = (j0 + J.nnz(), h0 + H.nnz(), g0 + gc.nnz())


def build(window: Window, T: float, opts: ExecOptions, kern: Kernels | None = None) -> Formulation:
    """The NLP of this window (``kern``: the node functions, this process's by default)."""
    t0 = time.perf_counter()
    kern = kern or kernels()
    spl = spline_for(window, opts)
    free = free_points(window, spl)
    nodes = nodes_for(window, T, opts)
    n_c = int(sum(f.size for f in free))
    specs = [
        ("limit", np.stack([nodes.limit - 1, nodes.limit, nodes.limit + 1], axis=1)),
        ("clearance", nodes.clear[:, None]),
        ("floor", nodes.floor[:, None]),
    ]
    used = np.unique(np.concatenate([s[1].ravel() for s in specs]))
    pos = np.full(int(used.max()) + 1, -1)
    pos[used] = np.arange(used.size)
    var, L = lifted(spl, free, used, T)
    n_v = L.shape[0]
    n_x = n_c + n_v
    X = ca.MX.sym("x", n_x)
    n_y = 9 * used.size  # the chain's coordinates at the used samples
    n_par = {"limit": 6, "clearance": 5 * N_POINTS, "floor": 0}
    n_p = n_y + sum(n_par[name] * s.shape[0] for name, s in specs) + N_NUMBERS
    P = ca.MX.sym("p", n_p)
    P_y = ca.reshape(P[:n_y], 9, used.size)
    R = P[n_p - N_NUMBERS :]
    Xv = ca.vertcat(ca.MX.zeros(1), X)  # index 0: "no variable"
    blocks: list[Block] = []
    n_g = n_v + sum(len(kern.block(name).labels) * s.shape[0] for name, s in specs)
    parts = _Parts(ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g))
    row0, p0 = 0, n_y
    for name, samples in specs:
        k = kern.block(name)
        n_nodes, n_in = samples.shape[0], 9 * samples.shape[1]
        blocks.append(Block(name, k, samples, row0))
        cols = pos[samples]  # (n_nodes, samples per node)
        # z per node: the chain's coordinates plus the lifted corrections (or 0)
        vidx = np.stack([var[:, cols[:, d]] for d in range(samples.shape[1])], axis=1)
        vidx = vidx.transpose(2, 1, 0).reshape(n_nodes, n_in)  # (node, 9 * d + c)
        Zp = ca.vertcat(*[P_y[:, cols[:, d].tolist()] for d in range(samples.shape[1])])
        Zv = ca.reshape(Xv[(vidx.T + 1).ravel(order="F").tolist()], n_in, n_nodes)
        Pb = ca.reshape(P[p0 : p0 + n_par[name] * n_nodes], n_par[name], n_nodes)
        p0 += n_par[name] * n_nodes
        parts.add(k, vidx, row0, [Zp + Zv, Pb, R])
        row0 += len(k.labels) * n_nodes
    # Lift rows: V - L c = 0 (linear).
    parts.g.append(X[n_c:] - ca.mtimes(ca.DM(L), X[:n_c]))
    f = parts.cost + opts.w_pull * ca.sumsqr(X[:n_c])
    nlp = {"x": X, "p": P, "f": f, "g": ca.vertcat(*parts.g)}
    derivatives = _derivatives(nlp, parts, L, n_c, row0, opts.w_pull)
    ipopt = dict(IPOPT)
    ipopt.update({"ipopt.max_iter": opts.max_iter, "ipopt.max_wall_time": opts.max_wall_time})
    stop = Deadline(n_x, n_g)
    ipopt["iteration_callback"] = stop
    ipopt.update(derivatives)
    # CasADi would otherwise recompute f, g and the multipliers at the solution by its own
    # derivatives of the NLP (Ipopt's own are the same numbers), and the parameters'
    # multipliers (nothing reads them).
    ipopt.update({f"calc_{k}": False for k in ("f", "g", "lam_x", "lam_p")})
    ipopt["no_nlp_grad"] = True
    solver = ca.nlpsol("executable", "ipopt", nlp, ipopt)
    # The rounds after a solve start from its primal and dual solution. Ipopt's warm start
    # is an option of the solver, so a second one on the same functions: a round after
    # tightened bounds took 100-120 iterations from a cold start (0.30 x 0.02 m), 21 from
    # the duals. The first solve stays cold: a warm start from zero multipliers took
    # 9 -> 30 iterations on 0.02 x 0.20 m and lost two grid obstacles.
    warm = dict(ipopt)
    warm.update({f"ipopt.{k}": v for k, v in WARM_START.items()})
    warm_solver = ca.nlpsol("executable_warm", "ipopt", nlp, warm)
    return Formulation(
        window,
        opts,
        T,
        spl,
        free,
        nodes,
        used,
        n_c,
        n_x,
        L,
        blocks,
        n_g,
        n_p,
        solver,
        warm_solver,
        time.perf_counter() - t0,
        stop,
        nlp,
        warm,
    )


def _derivatives(
    nlp: dict[str, Any], parts: _Parts, L: csc_matrix, n_c: int, row0: int, w_pull: float
) -> dict[str, ca.Function]:
    """Ipopt's grad_f, jac_g and hess_lag: the blocks' node derivatives scattered into the
    NLP's (each Jacobian entry has one source; a Hessian or gradient entry is the sum of
    its sources, one constant sparse product), the pull term's and the lift rows' own."""
    X, P, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
    n_x, n_g, n_v = X.shape[0], g.shape[0], L.shape[0]
    cuts, (n_jac, n_hess, n_grad) = parts.cuts, parts.sources
    Lc = L.tocoo()
    jr = np.concatenate([c.jac[0] for c in cuts] + [row0 + np.arange(n_v), row0 + Lc.row])
    jc = np.concatenate([c.jac[1] for c in cuts] + [n_c + np.arange(n_v), Lc.col])
    js = np.concatenate([c.jac[2] for c in cuts] + [n_jac + np.arange(n_v + Lc.nnz)])
    sp_j, where = _pattern(n_g, n_x, jr, jc)
    if sp_j.nnz() != js.size:
        raise AssertionError("two sources for one Jacobian entry")
    order = np.empty(js.size, dtype=np.int64)
    order[where] = js
    lift = ca.DM(np.concatenate([np.ones(n_v), -Lc.data]))
    jac = ca.MX(sp_j, ca.vertcat(*parts.jac, lift)[order.tolist()])

    hr = np.concatenate([c.hess[0] for c in cuts] + [np.arange(n_c)])
    hc = np.concatenate([c.hess[1] for c in cuts] + [np.arange(n_c)])
    hs = np.concatenate([c.hess[2] for c in cuts] + [np.full(n_c, n_hess)])
    sp_h, where_h = _pattern(n_x, n_x, hr, hc)
    total = csc_matrix((np.ones(hs.size), (where_h, hs)), shape=(sp_h.nnz(), n_hess + 1))
    hess = ca.MX(sp_h, ca.mtimes(ca.DM(total), ca.vertcat(*parts.hess, 2 * w_pull * parts.lam_f)))

    gv = np.concatenate([c.grad[0] for c in cuts])
    gs = np.concatenate([c.grad[1] for c in cuts])
    total_g = csc_matrix((np.ones(gs.size), (gv, gs)), shape=(n_x, n_grad))
    pull = ca.vertcat(2 * w_pull * X[:n_c], ca.MX.zeros(n_v))
    grad = ca.mtimes(ca.DM(total_g), ca.vertcat(*parts.grad)) + pull
    names = ["x", "p", "lam_f", "lam_g"]
    return {
        "grad_f": ca.Function("nlp_grad_f", [X, P], [f, grad], names[:2], ["f", "grad_f_x"]),
        "jac_g": ca.Function("nlp_jac_g", [X, P], [g, jac], names[:2], ["g", "jac_g_x"]),
        "hess_lag": ca.Function(
            "nlp_hess_l", [X, P, parts.lam_f, parts.lam_g], [hess], names, ["triu_hess_gamma_x_x"]
        ),
    }


def swing_mask(form: Formulation, k: np.ndarray) -> np.ndarray:
    """(2, len(k)) whether leg 0 / 1 swings at window samples k."""
    t = k * form.T
    return np.stack([swinging(form.window, leg, t) for leg in (0, 1)])


# Built formulations, most recently used last. Bounded: the step times (and so the window
# structure) come from the request. Each entry is small now (its node functions are the
# shared kernels; Ipopt's and MUMPS's memory is allocated per solve).
_CACHE: OrderedDict[Any, Formulation] = OrderedDict()
_CACHE_SIZE = 8
_CACHE_LOCK = threading.Lock()


def formulation_for(gait: Gait, T: float, opts: ExecOptions) -> tuple[Formulation, bool]:
    """The cached formulation for this phase structure; True when this call built it.
    Any robot: its numbers are parameters (:meth:`Formulation.numbers`)."""
    window = window_for(gait, WindowOptions())
    key = (window.structure(), T, opts)
    with _CACHE_LOCK:
        f = _CACHE.get(key)
        if f is not None:
            _CACHE.move_to_end(key)
            return f, False
        # Built on the structure's own window, not the request's: the same NLP whichever
        # request builds it (a request's window differs from another's by about 1e-15 s,
        # which moved a solve's last published digits: issue 26).
        f = build(canonical(window, WindowOptions()), T, opts)
        _CACHE[key] = f
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
        return f, True
