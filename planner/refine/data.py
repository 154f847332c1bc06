"""The request data of the refinement NLP, from the analytic plan (planner.refine).

Everything that changes from one plan to the next is a *parameter* of the cached solver
(:mod:`planner.refine.formulation`): the plan's coordinates in the window, the support
regions, ZMP reference, safety boundary, the bounds of every row (the requirement plus a
tightening, or the plan's own value where it is tighter, so that the warm start δ = 0 is
always feasible), the movable ZMP and joint nodes at the plan's own worst samples, and
the initial separating lines. :func:`prepare` builds them; :mod:`planner.refine.driver`
solves and checks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.footholds import Side, other
from planner.kinematics import joints_from_angles
from planner.refine.constraints import JOINT_ROWS, part_points, pose_of
from planner.refine.formulation import MOVABLE, MOVABLE_JOINTS, Formulation, lin_samples
from planner.refine.grid import GridOptions, window_for
from planner.robot import RobotModel

GRID = GridOptions()
# Tightening at the nodes where the analytic plan leaves room for it (it pays for the
# samples between nodes): the ZMP margin μ = plan's minimum + ZMP_TIGHTENING, the error
# bound ε = plan's maximum − ZMP_TIGHTENING, clearance δ ≤ CLEARANCE_TIGHTENING, swing
# soles FLOOR_MARGIN above the floor, joints JOINT_TIGHTENING inside their bounds. Where
# the plan itself is tighter at a node, the plan's own value there is the bound, so the
# warm start (the plan) is always feasible.
ZMP_TIGHTENING = 0.0005  # m
LIN_TIGHTENING = 0.0002  # m, on the linearised ZMP rows (see planner.refine.formulation)
CLEARANCE_TIGHTENING = 0.003  # m
FLOOR_MARGIN = 0.002  # m
JOINT_TIGHTENING = 0.003  # rad, joint bounds at the nodes (the samples between them)
DIRECTIONS = 720  # candidate normals when initialising the separating lines
JOINTS = ("hip", "knee", "ankle")


@dataclass(frozen=True)
class Data:
    """Everything request-specific: parameters, warm start and what the output needs."""

    p: np.ndarray  # the NLP's parameter vector
    x0: np.ndarray  # warm start
    lbg: np.ndarray  # row bounds (the linearised ZMP rows' are request data)
    ubg: np.ndarray
    i0: int  # sample index of the window start
    i1: int  # sample index of the window end
    sides: tuple[Side, Side]  # (first leg, second leg)
    tau: np.ndarray  # s, the window's sample times from its start
    limits: np.ndarray  # (12,) rad, joint bounds of the NLP (see joint_bounds)


def plan_coordinates(plan: Any) -> tuple[np.ndarray, tuple[Side, Side]]:
    """(9, n_samples) coordinates of the analytic plan: hip, trunk, first and second leg's
    ankle and foot angle."""
    first: Side = plan.problem.first_leg
    sides: tuple[Side, Side] = (first, other(first))
    m = plan.final
    rows = [m.hip_x, m.hip_z, np.broadcast_to(m.trunk, m.hip_x.shape)]
    for s in sides:
        f = getattr(m, s)
        rows += [f.x, f.z, f.pitch]
    return np.stack([np.asarray(r, dtype=float) for r in rows]), sides


def prepare(plan: Any, form: Formulation) -> Data:
    problem, grid, layout = plan.problem, form.grid, form.layout
    robot, T = problem.robot, problem.sample_time
    w = window_for(plan.gait, GRID)
    i0 = round(w.t0 / T)
    i1 = i0 + grid.n_samples - 1
    Y, sides = plan_coordinates(plan)
    s = i0 + grid.nodes
    sz = s[grid.zmp]
    from planner.pipeline import support_interval

    lo_s, hi_s = support_interval(robot, plan.final)
    lo, hi, zref = lo_s[sz], hi_s[sz], plan.zmp_ref[sz]
    zmp = plan.mb_final.zmp[sz]
    diag = plan.diagnostics
    m_a, e_a = float(diag["min_zmp_margin"]), float(diag["max_zmp_error"])
    margin = np.minimum(m_a + ZMP_TIGHTENING, np.minimum(zmp - lo, hi - zmp))
    err = np.maximum(e_a - ZMP_TIGHTENING, np.abs(zmp - zref))
    b = problem.boundary
    box = (b.x0, b.x1, b.top)
    Y0 = Y[:, s]
    px, pz, joints, soles = (np.asarray(v) for v in form.geometry.map(s.size)(Y0))
    sep, gap = init_lines(robot, form, px, pz, box)
    delta = np.clip(0.5 * gap, 0.0, CLEARANCE_TIGHTENING)
    floor = np.minimum(FLOOR_MARGIN, np.stack([soles[0:2].min(0), soles[2:4].min(0)]))
    wj = window_joints(robot, Y[:, i0 : i1 + 1])
    limits = joint_bounds(robot, joints, wj)
    # Linearised ZMP rows: the plan's ZMP gradient at every other sample, and the change
    # of ZMP each may take: to the support region less the margin and the error bound
    # (less LIN_TIGHTENING for what the linearisation leaves out), never excluding 0.
    sl = i0 + lin_samples(grid)
    pz_, jac = np.zeros(0), np.zeros((27, 0))
    if sl.size:
        grad = form.zmp_gradient.map(sl.size)
        pz_, jac = (np.asarray(v) for v in grad(Y[:, sl - 1], Y[:, sl], Y[:, sl + 1]))
        pz_ = pz_.reshape(-1)
    lo_l = np.maximum(lo_s[sl] + m_a, plan.zmp_ref[sl] - e_a) + LIN_TIGHTENING - pz_
    hi_l = np.minimum(hi_s[sl] - m_a, plan.zmp_ref[sl] + e_a) - LIN_TIGHTENING - pz_
    lbg, ubg = form.lbg.copy(), form.ubg.copy()
    rows = form.row_slice("zmp linearised")
    lbg[rows], ubg[rows] = np.minimum(lo_l, 0.0), np.maximum(hi_l, 0.0)
    for j, name in enumerate(JOINT_ROWS):
        rows = form.row_slice(name)
        lbg[rows] = np.minimum(limits[2 * j] + JOINT_TIGHTENING, joints[j])
        ubg[rows] = np.maximum(limits[2 * j + 1] - JOINT_TIGHTENING, joints[j])
    # Movable joint samples: where the plan is closest to each joint bound (row 2 j: the
    # lower bound of joint j, 2 j + 1: its upper bound), bounded as at the nodes.
    kj = joint_samples(wj, limits)
    vj = wj[np.arange(MOVABLE_JOINTS) // 2, kj]
    rows = form.row_slice("joint movable")
    lbg[rows] = np.minimum(limits[0::2].repeat(2) + JOINT_TIGHTENING, vj)
    ubg[rows] = np.maximum(limits[1::2].repeat(2) - JOINT_TIGHTENING, vj)
    b_j = np.concatenate([grid.basis(kj * T)[:, f] for f in layout.free], axis=1).T
    low = np.maximum(lo + margin, zref - err)
    high = np.minimum(hi - margin, zref + err)
    # Movable ZMP nodes at the plan's own worst samples, with the same bounds.
    km = movable_nodes(plan, grid, i0, lo_s, hi_s)
    zm, lom, him, rm = plan.mb_final.zmp[km], lo_s[km], hi_s[km], plan.zmp_ref[km]
    margin_m = np.minimum(m_a + ZMP_TIGHTENING, np.minimum(zm - lom, him - zm))
    err_m = np.maximum(e_a - ZMP_TIGHTENING, np.abs(zm - rm))
    low_m = np.maximum(lom + margin_m, rm - err_m)
    high_m = np.minimum(him - margin_m, rm + err_m)
    y_m = np.stack([Y[:, km - 1], Y[:, km], Y[:, km + 1]], axis=2).reshape(9, -1)
    tm = (np.stack([km - 1, km, km + 1], axis=1).reshape(-1) - i0) * T
    Bm = grid.basis(tm)  # (3 n_move, n_ctrl)
    b_m = np.concatenate([Bm[:, f] for f in layout.free], axis=1).T  # (n_motion, 3 n_move)
    p = form.params.pack(
        Y[:, s - 1],
        Y0,
        Y[:, s + 1],
        zref,
        low,
        high,
        box,
        delta,
        floor,
        jac,
        y_m,
        low_m,
        high_m,
        b_m,
        Y[:, i0 + kj],
        b_j,
    )
    x0 = layout.pack(np.zeros((grid.n_ctrl, 9)), sep)
    tau = plan.t[i0 : i1 + 1] - w.t0
    return Data(p=p, x0=x0, lbg=lbg, ubg=ubg, i0=i0, i1=i1, sides=sides, tau=tau, limits=limits)


def movable_nodes(plan: Any, grid: Any, i0: int, lo_s: np.ndarray, hi_s: np.ndarray) -> np.ndarray:
    """Absolute sample indices of the movable ZMP nodes (MOVABLE of them): the window's
    samples (not its two outermost on each side, nor fixed ZMP nodes) where the plan's
    ZMP error is largest, then where its margin is smallest, alternately."""
    k = i0 + np.arange(2, grid.n_samples - 2)
    k = k[~np.isin(k, i0 + grid.nodes[grid.zmp])]
    z = plan.mb_final.zmp[k]
    by = [
        np.argsort(-np.abs(z - plan.zmp_ref[k])),
        np.argsort(np.minimum(z - lo_s[k], hi_s[k] - z)),
    ]
    out: list[int] = []
    rank = [0, 0]
    while len(out) < MOVABLE:
        c = len(out) % 2
        while int(k[by[c][rank[c]]]) in out:
            rank[c] += 1
        out.append(int(k[by[c][rank[c]]]))
    return np.asarray(out, dtype=int)


def window_joints(robot: RobotModel, Y: np.ndarray) -> np.ndarray:
    """(6, n) hip, knee, ankle of the first leg, then the second, at every sample of the
    window from the coordinates Y (9, n)."""
    pose = pose_of(robot, list(Y))
    out = []
    for angles in (pose.left, pose.right):
        j = joints_from_angles(pose.trunk, angles)
        out += [np.broadcast_to(np.asarray(getattr(j, n), float), Y.shape[1:]) for n in JOINTS]
    return np.stack(out)


def joint_bounds(robot: RobotModel, node_joints: np.ndarray, wj: np.ndarray) -> np.ndarray:
    """(12,) joint bounds: the robot's (the knee's lower one is q_min), widened to the
    plan's own range in the window where the analytic plan goes beyond them (its joints
    ``wj`` at every sample of the window, see :func:`window_joints`, and at the nodes)."""
    jl = robot.joint_limits
    out = []
    for leg in (0, 1):
        for i, name in enumerate(JOINTS):
            v = np.concatenate([wj[3 * leg + i], node_joints[3 * leg + i]])
            lo, hi = getattr(jl, name)
            if name == "knee":
                lo = max(lo, robot.knee_min)
            out += [min(lo, float(v.min())), max(hi, float(v.max()))]
    return np.asarray(out)


def joint_samples(wj: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Window sample indices (MOVABLE_JOINTS): for joint j, the sample closest to its lower
    bound, then the one closest to its upper bound (the two outermost samples at each end
    excluded: the correction vanishes there)."""
    inner = wj[:, 2:-2]
    out = []
    for j in range(MOVABLE_JOINTS // 2):
        out += [
            2 + int(np.argmin(inner[j] - limits[2 * j])),
            2 + int(np.argmin(limits[2 * j + 1] - inner[j])),
        ]
    return np.asarray(out, dtype=int)


def init_lines(
    robot: RobotModel,
    form: Formulation,
    px: np.ndarray,
    pz: np.ndarray,
    box: tuple[float, float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """Separating lines (n_slots, 3) for the outline points px, pz (n_points, n_nodes) and
    the gap (m) each achieves: the best of ``DIRECTIONS`` unit normals, offset mid-way in
    the room left after the tightening (or on the boundary's side when there is none)."""
    parts = part_points(robot)
    x0, x1, top = box
    corners = np.array([[x0, 0.0], [x0, top], [x1, top], [x1, 0.0]])
    ang = np.linspace(0.0, np.pi, DIRECTIONS // 2 + 1)  # n_z >= 0
    nrm = np.stack([np.cos(ang), np.sin(ang)], axis=1)  # (D, 2)
    o_max = (corners @ nrm.T).max(axis=0)  # (D,)
    slots = form.layout.slots
    sep = np.zeros((len(slots), 3))
    gap = np.zeros(len(slots))
    for i, sl in enumerate(slots):
        k = parts[3 * sl.leg + sl.piece][sl.part]
        pts = np.stack([px[k, sl.node], pz[k, sl.node]], axis=1)
        g = (pts @ nrm.T).min(axis=0) - o_max
        j = int(np.argmax(g))
        gap[i] = g[j]
        room = max(g[j] - CLEARANCE_TIGHTENING, 0.0)
        sep[i] = [nrm[j, 0], nrm[j, 1], o_max[j] + 0.5 * room]
    return sep, gap
