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
from planner.kinematics import KinematicsError, frame_point, joints_from_angles, leg_fk
from planner.motion import FootTrack, Motion, legs
from planner.multibody import multibody
from planner.refine.constraints import (
    CLEARANCE_TIGHTENING,
    ZMP_TIGHTENING,
    outline_points,
    piece_ranges,
    pose_of,
)
from planner.refine.formulation import Formulation, formulation_for
from planner.refine.grid import (
    DEGREE,
    SWING_LEG,
    WINDOW_KINDS,
    GridOptions,
    Window,
    phases_for,
    window_for,
)
from planner.refine.variables import leg_coords
from planner.robot import RobotModel

GRID = GridOptions()
POST_RESERVE = 0.06  # s, kept from the budget for resampling and checks after Ipopt
SLIP_LIMIT = 2e-4  # m, largest stance-foot slip accepted at a 5 ms sample
# m: a sole corner may be this far below the floor at a 5 ms sample: the stance slip band
# (constraints.STANCE_SLIP) plus what a swing corner skimming the floor dips between nodes.
FLOOR_TOLERANCE = 2e-4
# ε at the nodes, as a fraction of the analytic plan's largest ZMP error: what the stance
# feet's micrometre lift and the samples between nodes add must fit in the rest
# (measured on the paper's case: 1.0 gave 5.0 mm at 5 ms for 4.1 mm, 0.7 gave 3.6 mm).
ERR_FACTOR = 0.7
LIFT_RAMP = 0.1  # s, see floor_lift
MIN_SOLVE = 0.02  # s, no solve is started with less time than this left
DIRECTIONS = 72  # candidate normals when initialising the separating lines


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
            "evaluation_times": int(form.grid.eval_t.size),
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
        t0 = time.perf_counter()
        res = form.solver(
            x0=data.x0, p=data.p, lbx=form.lbx, ubx=form.ubx, lbg=form.lbg, ubg=form.ubg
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
    viol = float(np.max(np.maximum(np.maximum(form.lbg - g, g - form.ubg), 0.0), initial=0))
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
    base: np.ndarray  # (n_ctrl, 9) control points, the fixed ones exact
    i0: int  # sample index of the window start
    i1: int  # sample index of the window end
    sides: tuple[Side, Side]  # (first leg, second leg)
    tau: np.ndarray  # s, the window's sample times from its start
    limits: np.ndarray  # (12,) rad, joint bounds of the NLP (see joint_bounds)


def plan_coordinates(plan: Any) -> tuple[np.ndarray, tuple[Side, Side]]:
    """(9, n_samples) coordinates of the analytic plan: hip, trunk, first and second leg."""
    first: Side = plan.problem.first_leg
    sides: tuple[Side, Side] = (first, other(first))
    pose = plan.pose
    rows = [pose.hip_x, pose.hip_z, np.broadcast_to(pose.trunk, pose.hip_x.shape)]
    for s in sides:
        leg = getattr(pose, s)
        rows += [leg.thigh, leg.shank, np.broadcast_to(leg.foot, pose.hip_x.shape)]
    return np.stack([np.asarray(r, dtype=float) for r in rows]), sides


def prepare(plan: Any, form: Formulation) -> Data:
    problem, grid, layout = plan.problem, form.grid, form.layout
    robot, T = problem.robot, problem.sample_time
    w = window_for(plan.gait, GRID)
    i0, i1 = round(w.t0 / T), round(w.t1 / T)
    Y, sides = plan_coordinates(plan)
    tau = plan.t[i0 : i1 + 1] - w.t0
    # End conditions: position, velocity, acceleration (central differences) at both ends.
    A0, A1 = _end_maps(grid)
    base = np.zeros((grid.n_ctrl, 9))
    n_end = A0.shape[0]
    for k in range(9):
        for i, A, sl in ((i0, A0, slice(0, n_end)), (i1, A1, slice(grid.n_ctrl - n_end, None))):
            base[sl, k] = np.linalg.solve(A, derivatives(Y[k], i, T)[:n_end])
    # Foot angles whose control points touch a support phase: 0, the foot flat (the
    # contract's stance foot), so it is exactly flat from touch-down to lift-off.
    for leg in (0, 1):
        k = leg_coords(leg)[2]
        fixed = np.setdiff1d(np.arange(DEGREE, grid.n_ctrl - DEGREE), layout.free[k])
        base[fixed, k] = 0.0
    # Warm start: least-squares fit of the free control points to the plan's samples.
    Bs = grid.basis(tau)
    ctrl = base.copy()
    for k in range(9):
        free = layout.free[k]
        if free.size == 0:
            continue
        mask = np.ones(grid.n_ctrl, dtype=bool)
        mask[free] = False
        rhs = Y[k, i0 : i1 + 1] - Bs[:, mask] @ base[mask, k]
        ctrl[free, k] = np.linalg.lstsq(Bs[:, free], rhs, rcond=None)[0]
    te = grid.eval_t
    abs_e = te + w.t0
    q_ref = np.stack([np.interp(abs_e, plan.t, Y[k]) for k in range(9)])
    q_warm = grid.basis(te) @ ctrl  # (n_eval, 9)
    # Support region at each evaluation time: the intersection over the neighbouring
    # samples, so a switch breakpoint gets the single support's (stricter) region.
    from planner.pipeline import support_interval

    lo_s, hi_s = support_interval(robot, plan.final)
    k = abs_e / T
    lo = np.full(te.size, -np.inf)
    hi = np.full(te.size, np.inf)
    for idx in (np.floor(k) - 1, np.floor(k), np.ceil(k), np.ceil(k) + 1):
        i = np.clip(idx.astype(int), 0, plan.t.size - 1)
        lo = np.maximum(lo, lo_s[i])
        hi = np.minimum(hi, hi_s[i])
    zref = np.interp(abs_e, plan.t, plan.zmp_ref)
    err_a = np.abs(np.interp(abs_e, plan.t, plan.mb_final.zmp - plan.zmp_ref))
    marg_a = np.minimum(
        np.interp(abs_e, plan.t, plan.mb_final.zmp) - lo,
        hi - np.interp(abs_e, plan.t, plan.mb_final.zmp),
    )
    diag = plan.diagnostics
    ref_margin = np.minimum(zref - lo, hi - zref)
    # μ: the analytic plan's smallest margin plus the tightening, but never more than the
    # reference's own margin less 1 mm (asking for the plan's margin + 0.1 mm where the
    # reference has 0.2 mm more made the NLP infeasible, measured).
    m_a = float(diag["min_zmp_margin"])
    margin = np.minimum(m_a + ZMP_TIGHTENING, ref_margin - 0.001)
    err = np.full(te.size, ERR_FACTOR * float(diag["max_zmp_error"]))
    ends = np.zeros(te.size, dtype=bool)
    ends[0] = ends[-1] = True  # pinned by the end conditions: the plan's own values
    margin = np.where(ends, np.minimum(margin, marg_a - 1e-6), margin)
    err = np.where(ends, np.maximum(err, err_a + 1e-6), err)
    b = problem.boundary
    box = (b.x0, b.x1, b.top)
    foothold = np.stack([np.interp(abs_e, plan.t, getattr(plan.final, s).x) for s in sides])
    sep, gap = init_lines(robot, form, q_warm, box)
    delta = np.clip(0.5 * gap, 0.0, CLEARANCE_TIGHTENING)
    limits = joint_bounds(robot, Y[:, i0 : i1 + 1])
    p = form.params.pack(base, q_ref, zref, lo, hi, margin, err, box, delta, foothold, limits)
    x0 = layout.pack(ctrl, sep)
    return Data(p=p, x0=x0, base=base, i0=i0, i1=i1, sides=sides, tau=tau, limits=limits)


def derivatives(y: np.ndarray, i: int, T: float) -> np.ndarray:
    """Position, velocity, acceleration and jerk of samples y at index i (central
    differences: the plan's own second-difference scheme for the acceleration)."""
    return np.array(
        [
            y[i],
            (y[i + 1] - y[i - 1]) / (2 * T),
            (y[i + 1] - 2 * y[i] + y[i - 1]) / T**2,
            (y[i + 2] - 2 * y[i + 1] + 2 * y[i - 1] - y[i - 2]) / (2 * T**3),
        ]
    )


def joint_bounds(robot: RobotModel, Y: np.ndarray) -> np.ndarray:
    """(12,) joint bounds: the robot's (the knee's lower one is q_min), widened to the
    plan's own range Y (9, n) where the analytic plan goes beyond them."""
    jl = robot.joint_limits
    out = []
    for leg in (0, 1):
        th, sh, ft = (Y[k] for k in leg_coords(leg))
        for name, v in (("hip", Y[2] - th), ("knee", th - sh), ("ankle", sh - ft)):
            lo, hi = getattr(jl, name)
            if name == "knee":
                lo = max(lo, robot.knee_min)
            out += [min(lo, float(v.min())), max(hi, float(v.max()))]
    return np.asarray(out)


def _end_maps(grid: Any) -> tuple[np.ndarray, np.ndarray]:
    from planner.refine.grid import end_matrices

    return end_matrices(grid)


def init_lines(
    robot: RobotModel, form: Formulation, q: np.ndarray, box: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Separating lines (n_slots, 3) for configurations q (n_eval, 9) and the gap (m) each
    achieves: the best of ``DIRECTIONS`` unit normals, offset mid-way in the room left
    after the tightening (or on the boundary's side when there is no room)."""
    xs, zs = outline_points(robot, pose_of(list(q.T)))
    px, pz = np.stack(xs, axis=1), np.stack(zs, axis=1)  # (n_eval, n_points)
    ranges = piece_ranges(robot)
    x0, x1, top = box
    corners = np.array([[x0, 0.0], [x0, top], [x1, top], [x1, 0.0]])
    ang = np.linspace(0.0, 2 * np.pi, DIRECTIONS, endpoint=False)
    nrm = np.stack([np.cos(ang), np.sin(ang)], axis=1)  # (D, 2)
    o_max = (corners @ nrm.T).max(axis=0)  # (D,)
    slots = form.layout.slots
    sep = np.zeros((len(slots), 3))
    gap = np.zeros(len(slots))
    for i, s in enumerate(slots):
        a, b = ranges[3 * s.leg + s.piece]
        pts = np.stack([px[s.node, a:b], pz[s.node, a:b]], axis=1)
        p_min = (pts @ nrm.T).min(axis=0)
        g = p_min - o_max
        j = int(np.argmax(g))
        gap[i] = g[j]
        room = max(g[j] - CLEARANCE_TIGHTENING, 0.0)
        sep[i] = [nrm[j, 0], nrm[j, 1], o_max[j] + 0.5 * room]
    return sep, gap


# Output ------------------------------------------------------------------------------------
def resampled_plan(plan: Any, form: Formulation, data: Data, x: np.ndarray) -> Any:
    """The plan with the window's motion replaced by the solution, at the sample time."""
    problem, robot = plan.problem, plan.problem.robot
    ctrl, _ = form.layout.unpack(x, data.base)
    q = (form.grid.basis(data.tau) @ ctrl).T  # (9, n_samples)
    sl = slice(data.i0, data.i1 + 1)
    m = plan.final
    hip_x, hip_z, trunk = m.hip_x.copy(), m.hip_z.copy(), np.array(m.trunk, dtype=float)
    if trunk.shape != hip_x.shape:
        trunk = np.broadcast_to(trunk, hip_x.shape).copy()
    hip_x[sl], hip_z[sl], trunk[sl] = q[0], q[1], q[2]
    pose = pose_of(list(q))
    tracks: dict[str, FootTrack] = {}
    max_slip = 0.0
    for leg, side in enumerate(data.sides):
        f: FootTrack = getattr(m, side)
        angles = pose.left if leg == 0 else pose.right
        _, (ax, az) = leg_fk(robot, q[0], q[1], angles)
        x_, z_, pitch = f.x.copy(), f.z.copy(), f.pitch.copy()
        # The solution's own feet: a stance ankle is on its foothold at the breakpoints
        # and within STANCE_SLIP between them (re-solving the leg for the exact foothold
        # would put that micrometre wobble into the finite-difference ZMP).
        sup = f.support[sl]
        # ... except that a stance sole never goes under the floor: where the slip band
        # took it below, the whole leg's ankle is lifted by a smooth ramp (0 at the
        # window's ends, at most STANCE_SLIP): clipping sample by sample put that
        # micrometre kink into the finite-difference ZMP (1 to 4 mm, measured).
        az = az + floor_lift(data.tau, az - f.z[sl], sup)
        x_[sl], z_[sl], pitch[sl] = ax, az, q[leg_coords(leg)[2]]
        slip = float(np.max(np.hypot(ax - f.x[sl], az - f.z[sl])[sup], initial=0.0))
        if slip > SLIP_LIMIT:
            raise RefinementRejected(f"the {side} stance foot slips {slip * 1000:.2f} mm")
        max_slip = max(max_slip, slip)
        tracks[side] = replace(f, x=x_, z=z_, pitch=pitch)
    motion = Motion(m.t, hip_x, hip_z, trunk, tracks["left"], tracks["right"])
    new_pose = legs(robot, motion)  # the solution's angles again (IK of its own FK)
    mb = multibody(robot, new_pose, problem.sample_time)
    from planner.pipeline import verify

    diag = verify(problem, motion, new_pose, plan.mb_first, mb, plan.zmp_ref)
    check_extra(robot, motion, new_pose, sl, data)
    old = plan.diagnostics
    if diag["max_zmp_error"] > old["max_zmp_error"] + 1e-6:
        raise RefinementRejected(
            f"ZMP error {diag['max_zmp_error']:.4f} m above the analytic plan's "
            f"{old['max_zmp_error']:.4f} m"
        )
    if diag["min_zmp_margin"] < old["min_zmp_margin"] - 1e-6:
        raise RefinementRejected(
            f"ZMP margin {diag['min_zmp_margin']:.4f} m below the analytic plan's "
            f"{old['min_zmp_margin']:.4f} m"
        )
    merged = {**old, **diag, "max_stance_slip": round(max_slip, 7)}
    return replace(plan, final=motion, pose=new_pose, mb_final=mb, diagnostics=merged)


def floor_lift(tau: np.ndarray, height: np.ndarray, support: np.ndarray) -> np.ndarray:
    """Smallest D · ramp(t) ≥ the dips under the floor (−height where in support), with
    ramp a smoothstep from 0 at the window's ends to 1 after LIFT_RAMP."""
    r = np.clip(np.minimum(tau, tau[-1] - tau) / LIFT_RAMP, 0.0, 1.0)
    ramp = r * r * (3 - 2 * r)
    dip = np.where(support, np.maximum(-height, 0.0), 0.0)
    need = np.where(ramp > 0, dip / np.maximum(ramp, 1e-12), 0.0)
    return float(need.max(initial=0.0)) * ramp


def check_extra(robot: RobotModel, m: Motion, pose: Any, sl: slice, data: Data) -> None:
    """Joint bounds of the NLP (the robot's limits, or the analytic plan's own range where
    it exceeds them) and the floor at every sample of the window."""
    tol = 1e-6
    for leg, side in enumerate(data.sides):
        j = joints_from_angles(pose.trunk, getattr(pose, side))
        for i, name in enumerate(("hip", "knee", "ankle")):
            lo, hi = data.limits[6 * leg + 2 * i], data.limits[6 * leg + 2 * i + 1]
            v = np.asarray(getattr(j, name))[sl]
            if v.min() < lo - tol or v.max() > hi + tol:
                raise RefinementRejected(f"{side} {name} joint beyond the analytic plan's range")
        f = getattr(m, side)
        ax, az, p = (np.asarray(v)[sl] for v in (f.x, f.z, f.pitch))
        for px in (-robot.foot.heel, robot.foot.toe):  # the sole's two corners
            _, z = frame_point(ax, az, p, px, -robot.ankle_height)
            if np.min(z) < -FLOOR_TOLERANCE:
                raise RefinementRejected(f"the {side} foot goes under the floor")
