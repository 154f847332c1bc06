"""The executable-motion NLP assembled from node blocks, with derivatives taken per node.

Decision vector: the free control points of the correction spline (see
:mod:`planner.executable.grid`), then the *lifted* corrections — the correction of every
coordinate that can move at every sample a row reads, tied to the control points by
linear equality rows V = L c. A node block then reads only its own samples' variables.

Why derivatives per node: CasADi's own derivatives of the whole problem were slow either
way — an SX graph with the blocks inlined at every node took 18-55 s to build (its
Hessian graph serialises to 667 MB), the same problem in MX with mapped blocks 0.9 s per
Hessian evaluation. Here every block's Jacobian and Hessian (of λ · rows + σ · cost) are
SX functions of the block's few inputs, built once (milliseconds), mapped over its nodes
and scattered into the global sparse matrices by constant index lists (a node's inputs
are either parameters or lifted variables, so the chain rule is a selection; Hessian
entries of samples shared by neighbouring nodes are summed by one sparse product). The
solver gets them as ``jac_g``, ``hess_lag`` and ``grad_f``.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from scipy.sparse import coo_matrix, csc_matrix

from planner.executable.grid import (
    ExecOptions,
    Nodes,
    Spline,
    free_points,
    nodes_for,
    spline_for,
    swinging,
)
from planner.executable.rows import (
    JOINTS,
    N_POINTS,
    clearance_block,
    floor_block,
    limit_block,
)
from planner.footholds import Gait
from planner.refine.grid import GridOptions, Window, window_for
from planner.robot import RobotModel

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


@dataclass(frozen=True)
class Block:
    """One kind of row, at its nodes: rows ``labels`` per node, node-major in g."""

    name: str
    fun: ca.Function  # (z, p) -> (rows, cost), see planner.executable.rows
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
    window: Window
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
    solver: ca.Function
    build_time: float  # s
    lock: threading.Lock = field(default_factory=threading.Lock)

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

    def violations(self, g: np.ndarray, lbg: np.ndarray) -> dict[str, float]:
        """Largest violation per row kind (rad, m, share of a limit)."""
        v = np.maximum(np.maximum(lbg - g, g - self.ubg), 0.0)
        out: dict[str, float] = {}
        for b in self.blocks:
            vb = v[b.row0 : b.row0 + b.n_rows].reshape(b.n_nodes, len(b.labels))
            for i, name in enumerate(b.labels):
                out[name] = max(out.get(name, 0.0), float(vb[:, i].max(initial=0.0)))
        lift = v[self.blocks[-1].row0 + self.blocks[-1].n_rows :]
        out["lift"] = float(lift.max(initial=0.0))
        return out


def _limit_bounds(robot: RobotModel, opts: ExecOptions, labels: list[str]) -> tuple[Any, Any]:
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

    X = ca.MX.sym("x", n_x)
    P_y = ca.MX.sym("py", 9, used.size)  # the chain's coordinates at the used samples
    n_par = {"limit": 6, "clearance": 5 * N_POINTS, "floor": 0}
    P_b = {sp[0]: ca.MX.sym(f"p_{sp[0]}", n_par[sp[0]], sp[3].shape[0]) for sp in specs}
    P = ca.vertcat(ca.vec(P_y), *[ca.vec(P_b[sp[0]]) for sp in specs])
    lam_f = ca.MX.sym("lam_f")
    Xv = ca.vertcat(ca.MX.zeros(1), X)  # index 0: "no variable"

    blocks: list[Block] = []
    g_parts: list[Any] = []
    lb_parts: list[np.ndarray] = []
    ub_parts: list[np.ndarray] = []
    jac_vals: list[Any] = []
    jac_r: list[np.ndarray] = []
    jac_c: list[np.ndarray] = []
    hes_vals: list[Any] = []
    hes_r: list[np.ndarray] = []
    hes_c: list[np.ndarray] = []
    grad_vals: list[Any] = []
    grad_rows: list[np.ndarray] = []
    cost: Any = 0
    row0 = 0
    n_g_nonlin = sum(len(sp[2]) * sp[3].shape[0] for sp in specs)
    lam_g = ca.MX.sym("lam_g", n_g_nonlin + n_v)
    for name, fun, labels, samples in specs:
        n_nodes, n_in = samples.shape[0], 9 * samples.shape[1]
        m = len(labels)
        blk = Block(name, fun, labels, samples, row0)
        blocks.append(blk)
        cols = pos[samples]  # (n_nodes, s)
        # z per node: the plan's coordinates plus the lifted corrections (or 0)
        vidx = np.stack([var[:, cols[:, d]] for d in range(samples.shape[1])], axis=1)
        vidx = vidx.transpose(2, 1, 0).reshape(n_nodes, n_in)  # (node, 9 * d + c)
        py = ca.horzcat(*[P_y[:, cols[:, d].tolist()] for d in range(samples.shape[1])])
        # py columns: d-major blocks of n_nodes; reorder to (n_in, n_nodes)
        Zp = ca.vertcat(*[py[:, d * n_nodes : (d + 1) * n_nodes] for d in range(samples.shape[1])])
        Zv = ca.reshape(Xv[(vidx.T + 1).ravel(order="F").tolist()], n_in, n_nodes)
        Z = Zp + Zv
        Pn = P_b[name]
        rows, node_cost = fun.map(n_nodes)(Z, Pn)
        g_parts.append(ca.vec(rows))
        if name == "limit":
            lo, hi = _limit_bounds(robot, opts, labels)
        elif name == "clearance":
            lo, hi = np.full(m, opts.clearance), np.full(m, np.inf)
        else:
            lo, hi = np.full(m, opts.floor), np.full(m, np.inf)
        lb_parts.append(np.tile(lo, n_nodes))
        ub_parts.append(np.tile(hi, n_nodes))
        cost = cost + ca.sum2(node_cost)
        # Jacobian: d rows / d z, kept where z is a variable.
        zs, ps = ca.SX.sym("z", n_in), ca.SX.sym("p", fun.size1_in(1))
        r_s, c_s = fun(zs, ps)
        J = ca.Function("J", [zs, ps], [ca.densify(ca.jacobian(r_s, zs))])
        Jm = ca.vec(J.map(n_nodes)(Z, Pn))  # entry (i, j, n) at i + m (j + n_in n)
        node, j_in = np.nonzero(vidx >= 0)
        ii = np.arange(m)
        e = (ii[None, :] + m * (j_in[:, None] + n_in * node[:, None])).ravel()
        jac_vals.append(Jm[e.tolist()])
        jac_r.append((row0 + ii[None, :] + m * node[:, None]).ravel())
        jac_c.append(np.repeat(vidx[node, j_in], m))
        # Hessian of λ · rows + σ · cost over z, upper triangle of the variables.
        lam_s, sig_s = ca.SX.sym("lam", m), ca.SX.sym("sig")
        Hs = ca.hessian(ca.dot(lam_s, r_s) + sig_s * c_s, zs)[0]
        H = ca.Function("H", [zs, ps, lam_s, sig_s], [ca.densify(Hs)])
        lam_b = ca.reshape(lam_g[row0 : row0 + m * n_nodes], m, n_nodes)
        Hm = ca.vec(H.map(n_nodes)(Z, Pn, lam_b, ca.repmat(lam_f, 1, n_nodes)))
        a_in, b_in = np.meshgrid(np.arange(n_in), np.arange(n_in), indexing="ij")
        va = vidx[:, a_in.ravel()]  # (n_nodes, n_in²)
        vb = vidx[:, b_in.ravel()]
        keep = (va >= 0) & (vb >= 0) & (va <= vb)
        node_h, flat = np.nonzero(keep)
        eh = a_in.ravel()[flat] + n_in * (b_in.ravel()[flat] + n_in * node_h)
        hes_vals.append(Hm[eh.tolist()])
        hes_r.append(va[node_h, flat])
        hes_c.append(vb[node_h, flat])
        # Cost gradient over z.
        if name == "limit":
            Gf = ca.Function("G", [zs, ps], [ca.gradient(c_s, zs)])
            Gm = ca.vec(Gf.map(n_nodes)(Z, Pn))
            eg = (j_in + n_in * node).tolist()
            grad_vals.append(Gm[eg])
            grad_rows.append(vidx[node, j_in])
        row0 += m * n_nodes
    # Lift rows: V - L c = 0 (linear).
    Lc = ca.mtimes(ca.DM(L), X[:n_c])
    g_parts.append(X[n_c:] - Lc)
    lb_parts.append(np.zeros(n_v))
    ub_parts.append(np.zeros(n_v))
    Lcoo = coo_matrix(L)
    jac_vals += [ca.DM.ones(n_v), ca.DM(-Lcoo.data)]
    jac_r += [row0 + np.arange(n_v), row0 + Lcoo.row]
    jac_c += [n_c + np.arange(n_v), Lcoo.col]
    n_g = row0 + n_v
    g = ca.vertcat(*g_parts)
    f = cost + opts.w_pull * ca.sumsqr(X[:n_c])
    # Global Jacobian.
    jr, jc = np.concatenate(jac_r), np.concatenate(jac_c)
    jv = ca.vertcat(*jac_vals)
    order = np.lexsort((jr, jc))
    Jsp = ca.Sparsity.triplet(n_g, n_x, jr[order].tolist(), jc[order].tolist())
    Jg = ca.MX(Jsp, jv[order.tolist()])
    # Global Hessian (upper triangle), duplicates summed; the pull's on the control points.
    hr = np.concatenate([*hes_r, np.arange(n_c)])
    hc = np.concatenate([*hes_c, np.arange(n_c)])
    hv = ca.vertcat(*hes_vals, ca.repmat(2 * opts.w_pull * lam_f, n_c, 1))
    key = hr * n_x + hc
    uniq, inv = np.unique(key, return_inverse=True)
    ur, uc = uniq // n_x, uniq % n_x
    order_h = np.lexsort((ur, uc))  # CasADi's column-major nonzero order
    rank = np.empty_like(order_h)
    rank[order_h] = np.arange(order_h.size)
    S = csc_matrix(
        (np.ones(key.size), (rank[inv], np.arange(key.size))), shape=(uniq.size, key.size)
    )
    Hsp = ca.Sparsity.triplet(n_x, n_x, ur[order_h].tolist(), uc[order_h].tolist())
    Hg = ca.MX(Hsp, ca.mtimes(ca.DM(S), hv))
    # Cost gradient.
    gr = np.concatenate([*grad_rows, np.arange(n_c)])
    gv = ca.vertcat(*grad_vals, 2 * opts.w_pull * X[:n_c])
    Gsum = csc_matrix((np.ones(gr.size), (gr, np.arange(gr.size))), shape=(n_x, gr.size))
    grad = ca.mtimes(ca.DM(Gsum), gv)

    jac_fun = ca.Function("jac_g", [X, P], [g, Jg], ["x", "p"], ["g", "jac_g_x"])
    hess_fun = ca.Function(
        "hess_lag",
        [X, P, lam_f, lam_g],
        [Hg],
        ["x", "p", "lam_f", "lam_g"],
        ["triu_hess_gamma_x_x"],
    )
    grad_fun = ca.Function("grad_f", [X, P], [f, grad], ["x", "p"], ["f", "grad_f_x"])
    ipopt = dict(IPOPT)
    ipopt.update(
        {
            "ipopt.max_iter": opts.max_iter,
            "jac_g": jac_fun,
            "hess_lag": hess_fun,
            "grad_f": grad_fun,
        }
    )
    solver = ca.nlpsol("executable", "ipopt", {"x": X, "p": P, "f": f, "g": g}, ipopt)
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
        time.perf_counter() - t0,
    )


def swing_mask(form: Formulation, k: np.ndarray) -> np.ndarray:
    """(2, len(k)) whether leg 0 / 1 swings at window samples k."""
    t = k * form.T
    return np.stack([swinging(form.window, leg, t) for leg in (0, 1)])


_CACHE: dict[Any, Formulation] = {}
_CACHE_LOCK = threading.Lock()


def formulation_for(
    robot: RobotModel, gait: Gait, T: float, opts: ExecOptions
) -> tuple[Formulation, bool]:
    """The cached formulation for this structure; True when this call built it."""
    window = window_for(gait, GridOptions())
    key = (robot, window.structure(), T, opts)
    with _CACHE_LOCK:
        f = _CACHE.get(key)
        if f is not None:
            return f, False
        f = build(robot, window, T, opts)
        _CACHE[key] = f
        return f, True
