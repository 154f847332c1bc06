"""Refine an analytic plan: data from the plan (:mod:`planner.refine.data`), one Ipopt
solve, checks, the new plan.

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
from planner.footholds import StepTimes
from planner.kinematics import KinematicsError, joints_from_angles
from planner.motion import FootTrack, Motion, legs
from planner.multibody import multibody
from planner.refine.data import GRID, Data, prepare
from planner.refine.formulation import (
    Formulation,
    formulation_for,
)
from planner.refine.grid import SWING_LEG, WINDOW_KINDS, Window, phases_for, window_for
from planner.refine.variables import leg_coords
from planner.robot import RobotModel

POST_RESERVE = 0.06  # s, kept from the budget for resampling and checks after Ipopt
SLIP_LIMIT = 1e-9  # m, stance feet do not move (their correction is exactly 0)
FLOOR_TOLERANCE = 1e-6  # m, the plan check's own (planner.pipeline.verify)
MIN_SOLVE = 0.02  # s, no solve is started with less time than this left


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
        return _fallback(plan, info, NOT_STARTED, t_start)
    t_prep = time.perf_counter()
    data = prepare(plan, form)
    form.prep_time = time.perf_counter() - t_prep
    left = deadline - time.perf_counter() - POST_RESERVE
    if left < MIN_SOLVE:
        return _fallback(plan, info, NOT_STARTED, t_start)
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
    if status != "solved" and best_x is not None:
        viol, objective = best_key
    solve = Solve(status, ipopt_status, iters, solve_time, objective, viol)
    if status != "solved":
        return _fallback(plan, info, solve, t_start)
    try:
        new = resampled_plan(plan, form, data, x)
    except (PlanProblem, KinematicsError, RefinementRejected) as exc:
        reason = exc.detail if isinstance(exc, PlanProblem) else str(exc)
        rejected = replace(solve, status="failed")
        return _fallback(plan, info, rejected, t_start, f"refined motion rejected: {reason}")
    _record(info, solve, t_start)
    info["after"] = _metrics(new.diagnostics)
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


@dataclass(frozen=True)
class Solve:
    """What a solve (or its absence) gives ``refinement``."""

    status: str  # the outcome: solved, max_time, infeasible, failed
    ipopt_status: str  # Ipopt's return status
    iterations: int  # count
    solve_time: float  # s, Ipopt's wall time
    objective: float | None
    violation: float | None  # largest constraint violation


NOT_STARTED = Solve("max_time", "Not_Started", 0, 0.0, None, None)


def _fallback(
    plan: Any, info: dict[str, Any], solve: Solve, t_start: float, reason: str | None = None
) -> Any:
    _record(info, solve, t_start)
    info.update(after=info["before"], returned="analytic plan")
    if reason:
        info["reason"] = reason
    return replace(plan, refinement=info)


def _record(info: dict[str, Any], solve: Solve, t_start: float) -> None:
    """The solve's part of ``refinement``, the same for a refined and an analytic plan."""
    info.update(
        status=solve.status,
        ipopt_status=solve.ipopt_status,
        iterations=solve.iterations,
        solve_time=round(solve.solve_time, 4),
        total_time=round(time.perf_counter() - t_start, 4),
        objective=solve.objective,
        constraint_violation=solve.violation,
    )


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
