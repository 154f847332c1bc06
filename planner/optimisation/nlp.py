"""The executable-motion NLP assembled from node blocks, with derivatives taken per node.

Decision vector: the free control points of the correction spline (see
:mod:`planner.optimisation.grid`), then the *lifted* corrections — the correction of every
coordinate that can move at every sample a row reads, tied to the control points by
linear equality rows V = L c. A node block then reads only its own samples' variables.

One SX graph: the node blocks of :mod:`planner.optimisation.rows` called on every node
(inlined), Ipopt with CasADi's exact Hessian and MUMPS. Building it takes 9-14 s (most of
it CasADi's derivative graphs), once per worker and phase structure; a second solver for
warm-started rounds shares the first's derivative functions (1.6 s more). The built
solvers are then called for every request (the same request gives the same bits
whatever came before: docs/decisions.md); the paper's case takes 9 iterations of about
0.08 s from the low swings. They stop at the request's deadline, at their iteration
limits, on a stall or once their rows are met, through an iteration callback.
Tried and not kept: the blocks' Jacobians and Hessians taken once per block and
scattered into the global matrices (build 0.7 s, derivatives checked against CasADi's own
to 1e-11), given to Ipopt as jac_g / hess_lag / grad_f: the same request then gave
different iterates from one solve to the next (14 to 60 iterations, some ending at the
wall-time limit), which the SX graph never did; the cause was not found.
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
from planner.optimisation.rows import JOINTS, N_POINTS, clearance_block, floor_block, limit_block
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
        self.met = False
        self.construct("executable_deadline", {})

    def watch(
        self,
        lbg: np.ndarray | None,
        ubg: np.ndarray | None,
        limit: float = math.inf,
        grace: float = 0.0,
        met_stop: int | None = None,
    ) -> None:
        """Before a solve (after :meth:`arm`): its row bounds, for the stall test (None:
        no stall test), the iterations it may take, its ``grace``: iterations more that
        it may take while its rows are as good as met (GRACE_FLOOR; needs bounds), and
        ``met_stop``: stop once the rows have been met (MET_FLOOR) for that many
        iterations (None: never; needs bounds)."""
        self.bounds = None if lbg is None or ubg is None else (lbg, ubg)
        self.history, self.stalled = [], False
        self.iterations, self.limit, self.grace, self.capped = 0, limit, grace, False
        self.met_stop, self.met = met_stop, False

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
            self.stalled = is_stalled(self.history)
            k = self.met_stop
            if k is not None and len(self.history) >= k:
                self.met = max(self.history[-k:]) <= MET_FLOOR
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
    fun: ca.Function  # (z, p) -> (rows, cost), see planner.optimisation.rows
    labels: list[str]
    samples: np.ndarray  # (n_nodes, n_in // 9) int: window samples each node reads
    row0: int  # first row in g

    @property
    def n_nodes(self) -> int:
        return int(self.samples.shape[0])

    @property
    def n_rows(self) -> int:
        return len(self.labels) * self.n_nodes


@dataclass
class Formulation:
    """A built executable-motion NLP (one per robot, sample time and window structure)."""

    robot: RobotModel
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
    lbg: np.ndarray
    ubg: np.ndarray
    solver: ca.Function  # Ipopt, called again for every request (see make_executable)
    warm_solver: ca.Function  # the same, started from given multipliers (later rounds)
    build_time: float  # s
    deadline: Deadline  # the solver's iteration callback (armed before each solve)
    # What the settled solvers are built from, on first use (settled_solver): the NLP,
    # and the warm solver's options (the derivative functions shared with the first)
    nlp: dict[str, Any]
    warm_options: dict[str, Any]
    settled: dict[bool, ca.Function] = field(default_factory=dict)
    # One solve at a time: the callback's deadline is the formulation's (the service's
    # workers are processes; threads share a worker's cache in the tests).
    lock: threading.Lock = field(default_factory=threading.Lock)

    def settled_solver(self, warm: bool) -> ca.Function:
        """The solver (cold or warm) whose cost weighs 100x and that stops only once the
        cost has settled (SETTLED), built on first use (warmup builds the default
        formulation's) from the same derivative functions (1.6 s each)."""
        if warm not in self.settled:
            opts = {**self.warm_options, **{f"ipopt.{k}": v for k, v in SETTLED.items()}}
            if not warm:
                for k in WARM_START:
                    opts.pop(f"ipopt.{k}")
            name = f"executable_settled_{int(warm)}"
            self.settled[warm] = ca.nlpsol(name, "ipopt", self.nlp, opts)
        return self.settled[warm]

    def block(self, name: str) -> Block:
        return next(b for b in self.blocks if b.name == name)

    def rows(self, name: str) -> slice:
        b = self.block(name)
        return slice(b.row0, b.row0 + b.n_rows)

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


def limit_bounds(robot: RobotModel, opts: ExecOptions, labels: list[str]) -> tuple[Any, Any]:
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


def build(robot: RobotModel, window: Window, T: float, opts: ExecOptions) -> Formulation:
    t0 = time.perf_counter()
    spl = spline_for(window, opts)
    free = free_points(window, spl)
    nodes = nodes_for(window, T, opts)
    n_c = int(sum(f.size for f in free))
    kl, kc, kf = nodes.limit, nodes.clear, nodes.floor
    f_lim, lab_lim = limit_block(robot, T, opts.w_speed, opts.w_lift, opts.zmp_spacing)
    f_clr, lab_clr = clearance_block(robot)
    f_flr, lab_flr = floor_block(robot)
    specs = [
        ("limit", f_lim, lab_lim, np.stack([kl - 1, kl, kl + 1], axis=1)),
        ("clearance", f_clr, lab_clr, kc[:, None]),
        ("floor", f_flr, lab_flr, kf[:, None]),
    ]
    used = np.unique(np.concatenate([s[3].ravel() for s in specs]))
    pos = np.full(int(used.max()) + 1, -1)
    pos[used] = np.arange(used.size)
    # Lifted corrections: (coordinate, used sample) where some free control point acts.
    B = spl.basis(used * T)
    var = np.full((9, used.size), -1)  # index into x of each lifted correction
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
    n_x = n_c + n_v
    L = csc_matrix((lift_v, (lift_r, lift_c)), shape=(n_v, n_c))

    X = ca.SX.sym("x", n_x)
    P_y = ca.SX.sym("py", 9, used.size)  # the chain's coordinates at the used samples
    n_par = {"limit": 6, "clearance": 5 * N_POINTS, "floor": 0}
    P_b = {sp[0]: ca.SX.sym(f"p_{sp[0]}", n_par[sp[0]], sp[3].shape[0]) for sp in specs}
    P = ca.vertcat(ca.vec(P_y), *[ca.vec(P_b[sp[0]]) for sp in specs])
    Xv = ca.vertcat(ca.SX.zeros(1), X)  # index 0: "no variable"

    blocks: list[Block] = []
    g_parts: list[Any] = []
    lb_parts: list[np.ndarray] = []
    ub_parts: list[np.ndarray] = []
    cost: Any = 0
    row0 = 0
    for name, fun, labels, samples in specs:
        n_nodes, n_in = samples.shape[0], 9 * samples.shape[1]
        m = len(labels)
        blocks.append(Block(name, fun, labels, samples, row0))
        cols = pos[samples]  # (n_nodes, samples per node)
        # z per node: the chain's coordinates plus the lifted corrections (or 0)
        vidx = np.stack([var[:, cols[:, d]] for d in range(samples.shape[1])], axis=1)
        vidx = vidx.transpose(2, 1, 0).reshape(n_nodes, n_in)  # (node, 9 * d + c)
        Zp = ca.vertcat(*[P_y[:, cols[:, d].tolist()] for d in range(samples.shape[1])])
        Zv = ca.reshape(Xv[(vidx.T + 1).ravel(order="F").tolist()], n_in, n_nodes)
        rows, node_cost = fun.map(n_nodes)(Zp + Zv, P_b[name])
        g_parts.append(ca.vec(rows))
        if name == "limit":
            lo, hi = limit_bounds(robot, opts, labels)
        elif name == "clearance":
            lo, hi = np.full(m, opts.clearance), np.full(m, np.inf)
        else:
            lo, hi = np.full(m, opts.floor), np.full(m, np.inf)
        lb_parts.append(np.tile(lo, n_nodes))
        ub_parts.append(np.tile(hi, n_nodes))
        cost = cost + ca.sum2(node_cost)
        row0 += m * n_nodes
    # Lift rows: V - L c = 0 (linear).
    g_parts.append(X[n_c:] - ca.mtimes(ca.DM(L), X[:n_c]))
    lb_parts.append(np.zeros(n_v))
    ub_parts.append(np.zeros(n_v))
    n_g = row0 + n_v
    f = cost + opts.w_pull * ca.sumsqr(X[:n_c])
    ipopt = dict(IPOPT)
    ipopt.update({"ipopt.max_iter": opts.max_iter, "ipopt.max_wall_time": opts.max_wall_time})
    stop = Deadline(n_x, n_g)
    ipopt["iteration_callback"] = stop
    nlp = {"x": X, "p": P, "f": f, "g": ca.vertcat(*g_parts)}
    solver = ca.nlpsol("executable", "ipopt", nlp, ipopt)
    # The rounds after a solve start from its primal and dual solution. Ipopt's warm start
    # is an option of the solver, so a second one, given the first's derivative functions
    # (1.6 s instead of 10 to build): a round after tightened bounds took 100-120
    # iterations from a cold start (0.30 x 0.02 m), 21 from the duals. The first solve
    # stays cold: a warm start from zero multipliers took 9 -> 30 iterations on
    # 0.02 x 0.20 m and lost two grid obstacles.
    warm = dict(ipopt)
    warm.update({f"ipopt.{k}": v for k, v in WARM_START.items()})
    shared = {"hess_lag": "nlp_hess_l", "jac_g": "nlp_jac_g", "grad_f": "nlp_grad_f"}
    warm.update({option: solver.get_function(name) for option, name in shared.items()})
    warm_solver = ca.nlpsol("executable_warm", "ipopt", nlp, warm)
    return Formulation(
        robot,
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
        np.concatenate(lb_parts),
        np.concatenate(ub_parts),
        solver,
        warm_solver,
        time.perf_counter() - t0,
        stop,
        nlp,
        warm,
    )


def swing_mask(form: Formulation, k: np.ndarray) -> np.ndarray:
    """(2, len(k)) whether leg 0 / 1 swings at window samples k."""
    t = k * form.T
    return np.stack([swinging(form.window, leg, t) for leg in (0, 1)])


# Built formulations, most recently used last. Bounded: the step times (and so the window
# structure) come from the request, and each entry holds its solver (about 0.4 GB). Four:
# two robots (HRP-2, Talos) at their request's timing and at planner.pipeline.attempts'
# faster crossing.
_CACHE: OrderedDict[Any, Formulation] = OrderedDict()
_CACHE_SIZE = 4
_CACHE_LOCK = threading.Lock()


def formulation_for(
    robot: RobotModel, gait: Gait, T: float, opts: ExecOptions
) -> tuple[Formulation, bool]:
    """The cached formulation for this structure; True when this call built it."""
    window = window_for(gait, WindowOptions())
    key = (robot, window.structure(), T, opts)
    with _CACHE_LOCK:
        f = _CACHE.get(key)
        if f is not None:
            _CACHE.move_to_end(key)
            return f, False
        # Built on the structure's own window, not the request's: the same NLP whichever
        # request builds it (a request's window differs from another's by about 1e-15 s,
        # which moved a solve's last published digits: issue 26).
        f = build(robot, canonical(window, WindowOptions()), T, opts)
        _CACHE[key] = f
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
        return f, True
