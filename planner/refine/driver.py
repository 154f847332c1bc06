"""Refine an analytic plan: data from the plan, one Ipopt solve, checks, the new plan.

:func:`refine_plan` is pure (the input plan is not changed) and always returns a valid
plan: the refined one when Ipopt succeeded and the refined motion, resampled at the
plan's sample time, passes every check of the analytic plan (:func:`planner.pipeline.
verify`: clearance at every sample, knees, ZMP in the support region) plus the joint
limits, the floor, and "no worse than the analytic plan" for the ZMP error and margin;
otherwise the analytic plan itself, with the reason in ``refinement``.

Time budget: ``max_wall_time`` bounds everything after the solver exists (preparing the
data, Ipopt, resampling and checks). Ipopt's own ``max_wall_time`` is an option fixed
when the solver is built, so the per-request deadline is enforced by the iteration
callback (checked at every iteration, as Ipopt checks its own limit), minus a reserve
for the checks after it; ``ipopt.max_wall_time`` and ``max_iter`` remain absolute caps.
Building the solver (first call in a process, see :func:`warmup`) is not counted: it is
reported as ``build_time``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from planner.errors import Problem as PlanProblem
from planner.footholds import Side, StepTimes, other
from planner.kinematics import KinematicsError, joints_from_angles
from planner.motion import FootTrack, Motion, legs
from planner.multibody import multibody
from planner.refine.constraints import JOINT_ROWS, part_points, pose_of
from planner.refine.formulation import (
    MOVABLE,
    MOVABLE_JOINTS,
    Formulation,
    formulation_for,
    lin_samples,
)
from planner.refine.grid import SWING_LEG, WINDOW_KINDS, GridOptions, Window, phases_for, window_for
from planner.refine.variables import leg_coords
from planner.robot import RobotModel

GRID = GridOptions()
POST_RESERVE = 0.06  # s, kept from the budget for resampling and checks after Ipopt
SLIP_LIMIT = 1e-9  # m, stance feet do not move (their correction is exactly 0)
FLOOR_TOLERANCE = 1e-6  # m, the plan check's own (planner.pipeline.verify)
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
MIN_SOLVE = 0.02  # s, no solve is started with less time than this left
DIRECTIONS = 720  # candidate normals when initialising the separating lines


# Entry points ---------------------------------------------------------------------------
def warmup(robot: RobotModel, times: StepTimes | None = None, sample_time: float = 0.005) -> float:
    """Build (and cache) the solver for plans with these step times and sample time
    (the defaults: the request defaults); returns the build time, s (0 when cached)."""
    window = window_from_times(times or StepTimes())
    form, built = formulation_for(robot, window, GRID, sample_time)
    return form.build_time if built else 0.0


def window_from_times(times: StepTimes) -> Window:
    """The window's phases for these step times (the structure a plan would have)."""
    durations: list[tuple[float, int | None, str]] = []
    for i, kind in enumerate(WINDOW_KINDS):
        if i > 0:
            durations.append((times.over_double, None, kind))
        durations.append((times.over_single, SWING_LEG[kind], kind))
    return Window(0.0, sum(d for d, _, _ in durations), phases_for(durations, GRID))


def refine_plan(plan: Any, max_wall_time: float) -> Any:
    """A new plan with the step-over window re-optimised (or the analytic one) and
    ``refinement`` filled in."""
    t_call = time.perf_counter()
    problem = plan.problem
    robot = problem.robot
    window = window_for(plan.gait, GRID)
    form, built = formulation_for(robot, window, GRID, problem.sample_time)
    build_time = form.build_time if built else 0.0
    t_start = time.perf_counter()  # the budget starts once the solver exists
    deadline = t_start + max_wall_time
    before = _metrics(plan.diagnostics)
    info: dict[str, Any] = {
        "build_time": round(build_time, 4),
        "before": before,
        "grid": {
            "window": [round(window.t0, 6), round(window.t1, 6)],
            "intervals": form.grid.n_intervals,
            "nodes": int(form.grid.nodes.size),
            "zmp_nodes": int(form.grid.zmp.sum()),
            "clearance_slots": len(form.layout.slots),
            "variables": form.layout.n_x,
            "constraints": form.n_g,
        },
    }
    # Not even started when the budget cannot cover the preparation measured last time.
    if max_wall_time < form.prep_time + POST_RESERVE + MIN_SOLVE:
        return _fallback(plan, info, "max_time", "Not_Started", 0, 0.0, None, None, t_start)
    t_prep = time.perf_counter()
    data = prepare(plan, form)
    form.prep_time = time.perf_counter() - t_prep
    left = deadline - time.perf_counter() - POST_RESERVE
    if left < MIN_SOLVE:
        return _fallback(plan, info, "max_time", "Not_Started", 0, 0.0, None, None, t_start)
    with form.lock:
        form.best.reset(deadline=time.perf_counter() + left)
        form.best.lbg, form.best.ubg = data.lbg, data.ubg
        t0 = time.perf_counter()
        res = form.solver(
            x0=data.x0, p=data.p, lbx=form.lbx, ubx=form.ubx, lbg=data.lbg, ubg=data.ubg
        )
        solve_time = time.perf_counter() - t0
        stats = form.solver.stats()
        iters = int(stats.get("iter_count", form.best.iterations))
        ipopt_status = str(stats.get("return_status", "unknown"))
        timed_out = form.best.timed_out
        best_x, best_key = form.best.best_x, form.best.best_key
    status = _status(ipopt_status, timed_out)
    x = np.asarray(res["x"]).reshape(-1)
    g = np.asarray(res["g"]).reshape(-1)
    viol = float(np.max(np.maximum(np.maximum(data.lbg - g, g - data.ubg), 0.0), initial=0))
    objective = float(res["f"])
    if status != "solved":
        if best_x is not None:
            viol, objective = best_key
        return _fallback(
            plan, info, status, ipopt_status, iters, solve_time, objective, viol, t_start
        )
    try:
        new = resampled_plan(plan, form, data, x)
    except (PlanProblem, KinematicsError, RefinementRejected) as exc:
        reason = exc.detail if isinstance(exc, PlanProblem) else str(exc)
        return _fallback(
            plan,
            info,
            "failed",
            ipopt_status,
            iters,
            solve_time,
            objective,
            viol,
            t_start,
            reason=f"refined motion rejected: {reason}",
        )
    info.update(
        status="solved",
        ipopt_status=ipopt_status,
        iterations=iters,
        solve_time=round(solve_time, 4),
        total_time=round(time.perf_counter() - t_start, 4),
        objective=objective,
        constraint_violation=viol,
        after=_metrics(new.diagnostics),
    )
    diag = dict(new.diagnostics)
    timings = dict(diag.get("timings_ms", {}))
    timings["refine"] = round((time.perf_counter() - t_call) * 1000, 3)
    diag["timings_ms"] = timings
    return replace(new, diagnostics=diag, refinement=info)


class RefinementRejected(ValueError):
    """A refined motion that breaks a property the analytic plan has."""


def _metrics(diag: dict[str, Any]) -> dict[str, float]:
    keys = ("min_clearance", "min_zmp_margin", "max_zmp_error", "min_knee_angle")
    return {k: diag[k] for k in keys if k in diag}


def _status(ipopt_status: str, timed_out: bool) -> str:
    if ipopt_status in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        return "solved"
    if timed_out or ipopt_status == "Maximum_WallTime_Exceeded":
        return "max_time"
    if ipopt_status == "Infeasible_Problem_Detected":
        return "infeasible"
    return "failed"


def _fallback(
    plan: Any,
    info: dict[str, Any],
    status: str,
    ipopt_status: str,
    iters: int,
    solve_time: float,
    objective: float | None,
    viol: float | None,
    t_start: float,
    reason: str | None = None,
) -> Any:
    info.update(
        status=status,
        ipopt_status=ipopt_status,
        iterations=iters,
        solve_time=round(solve_time, 4),
        total_time=round(time.perf_counter() - t_start, 4),
        objective=objective,
        constraint_violation=viol,
        after=info["before"],
        returned="analytic plan",
    )
    if reason:
        info["reason"] = reason
    return replace(plan, refinement=info)


# Data from the analytic plan -------------------------------------------------------------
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


JOINTS = ("hip", "knee", "ankle")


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


# Output ------------------------------------------------------------------------------------
def resampled_plan(plan: Any, form: Formulation, data: Data, x: np.ndarray) -> Any:
    """The plan with the window's motion corrected by the solution, at the sample time."""
    problem, robot = plan.problem, plan.problem.robot
    ctrl, _ = form.layout.unpack(x)
    d = (form.grid.basis(data.tau) @ ctrl).T  # (9, n_samples): the correction
    sl = slice(data.i0, data.i1 + 1)
    m = plan.final
    hip_x, hip_z = m.hip_x.copy(), m.hip_z.copy()
    trunk = np.broadcast_to(np.asarray(m.trunk, dtype=float), hip_x.shape).copy()
    hip_x[sl] += d[0]
    hip_z[sl] += d[1]
    trunk[sl] += d[2]
    tracks: dict[str, FootTrack] = {}
    max_slip = 0.0
    for leg, side in enumerate(data.sides):
        f: FootTrack = getattr(m, side)
        kx, kz, kp = leg_coords(leg)
        x_, z_, pitch = f.x.copy(), f.z.copy(), f.pitch.copy()
        # The correction is 0 where the foot bears weight (its control points are); make
        # it exactly 0 there (the basis evaluation leaves round-off at the switches).
        d[[kx, kz, kp]] *= ~f.support[sl]
        x_[sl] += d[kx]
        z_[sl] += d[kz]
        pitch[sl] += d[kp]
        sup = f.support
        slip = float(np.max(np.hypot(x_ - f.x, z_ - f.z)[sup], initial=0.0))
        if slip > SLIP_LIMIT or np.any(pitch[sup] != f.pitch[sup]):
            raise RefinementRejected(f"the {side} stance foot moves ({slip * 1000:.4f} mm)")
        max_slip = max(max_slip, slip)
        tracks[side] = replace(f, x=x_, z=z_, pitch=pitch)
    motion = Motion(m.t, hip_x, hip_z, trunk, tracks["left"], tracks["right"])
    new_pose = legs(robot, motion)
    mb = multibody(robot, new_pose, problem.sample_time)
    from planner.pipeline import verify

    diag = verify(problem, motion, new_pose, plan.mb_first, mb, plan.zmp_ref)
    check_joints(new_pose, sl, data)
    old = plan.diagnostics
    if diag["max_zmp_error"] > old["max_zmp_error"]:
        raise RefinementRejected(
            f"ZMP error {diag['max_zmp_error']:.6f} m above the analytic plan's "
            f"{old['max_zmp_error']:.6f} m"
        )
    if diag["min_zmp_margin"] < old["min_zmp_margin"]:
        raise RefinementRejected(
            f"ZMP margin {diag['min_zmp_margin']:.6f} m below the analytic plan's "
            f"{old['min_zmp_margin']:.6f} m"
        )
    merged = {**old, **diag, "max_stance_slip": round(max_slip, 7)}
    return replace(plan, final=motion, pose=new_pose, mb_final=mb, diagnostics=merged)


def check_joints(pose: Any, sl: slice, data: Data) -> None:
    """Joint bounds of the NLP (the robot's limits, or the analytic plan's own range where
    it exceeds them) at every sample of the window."""
    tol = 1e-6
    for leg, side in enumerate(data.sides):
        j = joints_from_angles(pose.trunk, getattr(pose, side))
        for i, name in enumerate(("hip", "knee", "ankle")):
            lo, hi = data.limits[6 * leg + 2 * i], data.limits[6 * leg + 2 * i + 1]
            v = np.asarray(getattr(j, name))[sl]
            if v.min() < lo - tol or v.max() > hi + tol:
                raise RefinementRejected(f"{side} {name} joint beyond the analytic plan's range")
