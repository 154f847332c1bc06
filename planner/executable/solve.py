"""A request for the executable-motion problem: its parameters, the solves, the motion.

Parameters (:func:`make_executable`): the chain's coordinates at the samples the rows
read; per limit node the support region (the stance sole, or both soles' hull) and each
leg's share of the ground reaction; per clearance node and leg part a separating line of
the safety boundary and the part's outline points nearest it. A line is the supporting
line through the boundary's nearer top corner whose normal leaves the part farthest
away (:func:`separating_lines`, eq. 3's boundary o1..o4 of the paper): for a convex part
its signed distance to the boundary. The lines come from the current motion, so after a
solve whose motion still touches the boundary between nodes they are chosen again from
it and the problem solved again, warm-started (at most ``ExecOptions.rounds`` solves).

Rows that nothing can satisfy — a stance foot resting next to the boundary closer than
the clearance margin, a sole just lifting off below the floor margin — ask only not to
get worse there (their lower bounds per request).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from planner.checks import leg_clearances, support_interval
from planner.dynamics import support_weight_terms
from planner.executable.grid import ExecOptions
from planner.executable.nlp import Formulation, formulation_for, swing_mask
from planner.executable.rows import N_POINTS, PARTS, POINTS_PER_PART, pose_of
from planner.footholds import Gait, Side, other
from planner.kinematics import KinematicsError, link_states
from planner.motion import FootTrack, Motion, legs
from planner.problem import Boundary, Problem
from planner.robot import RobotModel


@dataclass(frozen=True)
class Outcome:
    """The second stage's result: the motion (None when Ipopt gave nothing usable)."""

    motion: Motion | None
    status: str  # solved, max_iter, infeasible, failed (the last solve)
    iterations: int  # over every solve
    solve_time: float  # s, over every solve
    build_time: float  # s, 0 when the solver was already built
    rounds: int  # solves
    violations: dict[str, float]  # largest row violation per kind, last solve
    size: tuple[int, int]  # variables, constraints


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


def separating_lines(
    robot: RobotModel, y: np.ndarray, b: Boundary
) -> tuple[np.ndarray, np.ndarray]:
    """Per clearance node (rows of y): the clearance block's parameters (5 N_POINTS,
    n: per point the line n_x, n_z, offset and the point's local x, z) and each point's
    distance to its line (N_POINTS, n; see the module docstring)."""
    n = y.shape[0]
    theta = np.linspace(0.0, np.pi, 73)
    nx, nz = np.cos(theta), np.sin(theta)
    off = nx * np.where(theta <= np.pi / 2, b.x1, b.x0) + nz * b.top
    par = np.zeros((N_POINTS, 5, n))
    dist = np.zeros((N_POINTS, n))
    ls = link_states(robot, pose_of(robot, y.T))
    col = 0
    for leg in (0, 1):
        for part, m in zip(PARTS, POINTS_PER_PART, strict=True):
            link = ls[1 + 3 * leg + PARTS.index(part)]
            local = np.asarray(getattr(robot.outlines, part), dtype=float)
            px, pz = link.point(local[:, 0][:, None], local[:, 1][:, None])  # (pts, n)
            d = px[:, :, None] * nx + pz[:, :, None] * nz - off  # (pts, n, angle)
            best = np.argmax(d.min(axis=0), axis=1)
            dd = d[:, np.arange(n), best]  # (pts, n)
            order = np.argsort(dd, axis=0)[:m]
            for j in range(m):
                par[col, :3] = np.stack([nx[best], nz[best], off[best]])
                par[col, 3:] = local[order[j]].T
                dist[col] = np.take_along_axis(dd, order[j][None, :], axis=0)[0]
                col += 1
    return par.reshape(5 * N_POINTS, n), dist


def reaction_shares(m: Motion, first: Side, k: np.ndarray) -> np.ndarray:
    """(4, len(k)) each leg's share of the ground reaction a + b p at plan samples k, legs
    as first / second: the rule of the plan's own torques
    (:func:`planner.dynamics.support_weight_terms`, before its clipping)."""
    a, b = m.foot(first), m.foot(other(first))
    return np.stack(support_weight_terms(a.x[k], b.x[k], a.support[k], b.support[k]))


def _floor_bounds(form: Formulation, y: np.ndarray, robot: RobotModel) -> np.ndarray:
    """Lower bounds of the floor rows: the margin for a swinging sole (or what it has now,
    if less: just lifted off), none for a standing one."""
    kf = form.nodes.floor
    sw = swing_mask(form, kf)  # (2, n)
    out = np.empty((kf.size, 4))
    for leg in (0, 1):
        az, pitch = y[:, 4 + 3 * leg], y[:, 5 + 3 * leg]
        for c, px in enumerate((-robot.foot.heel, robot.foot.toe)):
            sole = az + np.sin(pitch) * px - np.cos(pitch) * robot.ankle_height
            bound = np.minimum(form.opts.floor, sole - 1e-6)
            out[:, 2 * leg + c] = np.where(sw[leg], bound, -1.0)
    return out.reshape(-1)


def make_executable(
    problem: Problem, gait: Gait, motion: Motion, opts: ExecOptions | None = None
) -> Outcome:
    """The chain's ``motion`` made to keep every limit (see :mod:`planner.executable`)."""
    opts = opts or ExecOptions()
    robot, T, first = problem.robot, problem.sample_time, problem.first_leg
    form, built = formulation_for(robot, gait, T, opts)
    k0 = round(form.window.t0 / T)
    y_plan = coordinates(motion, first)
    n_win = round(form.window.duration / T) + 1
    kl, kc, kf = form.nodes.limit, form.nodes.clear, form.nodes.floor
    lo, hi = support_interval(robot, motion)
    p_limit = np.vstack(
        [
            reaction_shares(motion, first, k0 + kl),
            lo[k0 + kl] + opts.zmp_margin,
            hi[k0 + kl] - opts.zmp_margin,
        ]
    )
    p_plan = y_plan[k0 + form.used].T
    x = np.zeros(form.n_x)
    t_win = np.arange(n_win) * T
    iters, solve_time, status, rounds = 0, 0.0, "failed", 0
    viol: dict[str, float] = {}
    result: Motion | None = None
    for rounds in range(1, opts.rounds + 1):  # noqa: B007 (reported)
        y_now = y_plan[k0 : k0 + n_win] + form.correction(x, t_win)
        p_clear, dist = separating_lines(robot, y_now[kc], problem.boundary)
        lbg = form.lbg.copy()
        lbg[form.rows("clearance")] = np.where(
            dist >= 0.0, np.minimum(opts.clearance, dist - 1e-5), opts.clearance
        ).reshape(-1, order="F")
        lbg[form.rows("floor")] = _floor_bounds(form, y_now[kf], robot)
        p = np.concatenate([a.reshape(-1, order="F") for a in (p_plan, p_limit, p_clear)])
        t1 = time.perf_counter()
        solver = form.fresh_solver()  # a plan depends on its request only
        sol = solver(x0=x, p=p, lbg=lbg, ubg=form.ubg)
        stats = solver.stats()
        solve_time += time.perf_counter() - t1
        iters += int(stats.get("iter_count", 0))
        status = _status(str(stats.get("return_status", "")))
        x = np.asarray(sol["x"]).reshape(-1)
        x[form.n_c :] = form.lift @ x[: form.n_c]  # exact ties for the next warm start
        viol = form.violations(np.asarray(sol["g"]).reshape(-1), lbg)
        y = y_plan[k0 : k0 + n_win] + form.correction(x, t_win)
        result = with_coordinates(motion, first, k0, y)
        if max(viol.values(), default=0.0) > 1e-4:
            break  # the problem itself is not met: another round would not help
        if _clear(problem, result, k0, n_win):
            break
    return Outcome(
        result,
        status,
        iters,
        round(solve_time, 4),
        round(form.build_time if built else 0.0, 4),
        rounds,
        {k: round(v, 6) for k, v in viol.items()},
        (form.n_x, form.n_g),
    )


def _clear(problem: Problem, m: Motion, k0: int, n: int) -> bool:
    """Every leg outline outside the safety boundary at every sample of the window."""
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
        "User_Requested_Stop": "max_time",
        "Infeasible_Problem_Detected": "infeasible",
    }.get(s, "failed")
