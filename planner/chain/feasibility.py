"""Feasibility in double support (paper §IV.A, Fig. 4, eqs. 2-4).

The straddle decides what can be stepped over: both feet flat, the front (first) foot's
heel at the safety boundary's far face (o4), the rear foot ``X_aDS`` behind it, the hip
at ``X_hDS = X_r + δ_DS X_aDS`` (eq. 4; δ_DS from the table the pattern generator builds,
``planner.chain.delta``) and height ``Z_hDS``. A configuration is valid when both leg outlines
(thigh, shank l1..l7, foot) stay out of the boundary (oriented-area test, eqs. 2-3),
both knees are bent at least ``q_min``, and every joint is within its limits — for the
hip anywhere within ``hip_tolerance`` of X_hDS, since the preview loops place it only
approximately.

Search (vectorised; no loop over grid points): for every candidate step length on a
2.5 mm grid, the highest hip the knees allow (knee = q_min) is analytic; lowering the
hip only bends the knees further towards the obstacle, so the collision-free heights
form an interval below it, whose lower end is found by a bisection run on all
candidate lengths at once. X_aDS is the shortest length whose interval is not empty.
Z_hDS: the nominal walking height when it lies in the interval ("for small obstacles
the standard ... hip height"), else the interval's lower end (the minimal hip height,
farthest from a stretched knee).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.problem import Problem
from planner.robot.collision import Boundary, leg_hits_box, leg_segments, segments_box_distance
from planner.robot.kinematics import leg_ik
from planner.robot.model import RobotModel

L_STEP = 0.0025  # m, step-length grid
Z_STEP = 0.0025  # m, hip-height grid
L_CAP = 1.2  # m, longest straddle considered
SWEEP_STEP = 0.004  # m, hip travel sampling in the confirmation
SWEEP_BACK = 0.05  # m, hip travel beyond the stance foot that is checked
MAX_LENGTHS = 40  # lengths tried in the confirmation before giving up
HEEL_GAP = 0.001  # m, front heel behind o4: eq. 3 counts touching as a collision


@dataclass(frozen=True)
class Feasibility:
    feasible: bool
    reason: str | None
    step_length: float  # m, X_aDS (front ankle − rear ankle)
    hip_height: float  # m, Z_hDS
    rear_ankle_x: float  # m
    front_ankle_x: float  # m
    hip_x: float  # m, X_hDS = X_r + δ_DS X_aDS
    delta_ds: float  # δ_DS used
    knee_rear: float  # rad, knee angle in the straddle
    knee_front: float  # rad
    clearance: float  # m, smallest leg-to-boundary distance in the straddle
    hip_height_raised: bool  # Z_hDS above the nominal walking height
    standard_height: bool  # the nominal walking height was kept


def knee_reach(robot: RobotModel, knee: float | None = None) -> float:
    """Hip-to-ankle distance (m) with the knee bent exactly ``knee`` (default q_min)."""
    lu, ll = robot.thigh_length, robot.shank_length
    q = robot.knee_min if knee is None else knee
    return math.sqrt(lu * lu + ll * ll + 2 * lu * ll * math.cos(q))


def _leg_ok(
    robot: RobotModel, b: Boundary, xa: Any, x_h: Any, z_h: Any, reach: float, margin: float
) -> np.ndarray:
    """A flat-footed leg with its ankle at (xa, ankle height): reach with the knee bent at
    least q_min, joint limits (trunk upright), thigh and shank at least ``margin`` from the
    boundary and the foot out of it (it stands right next to it). Broadcasts."""
    za = robot.ankle_height
    x_h, z_h, xa = np.broadcast_arrays(x_h, z_h, xa)
    jl = robot.joint_limits
    reach_ok = np.hypot(xa - x_h, za - z_h) <= reach + 1e-12
    leg = leg_ik(robot, x_h, z_h, xa, za, 0.0, clip=True)
    hip, knee, ankle = -leg.thigh, leg.thigh - leg.shank, leg.shank  # trunk and foot at 0
    limits_ok = (
        (hip >= jl.hip[0])
        & (hip <= jl.hip[1])
        & (knee <= jl.knee[1])
        & (ankle >= jl.ankle[0])
        & (ankle <= jl.ankle[1])
    )
    grown = Boundary(b.x0 - margin, b.x1 + margin, b.top + margin)
    hit = leg_hits_box(robot, x_h, z_h, leg, grown, foot_box=b)
    return reach_ok & limits_ok & ~hit


def _valid(
    robot: RobotModel,
    b: Boundary,
    x_r: Any,
    x_f: Any,
    x_h: Any,
    z_h: Any,
    reach: float,
    margin: float,
) -> np.ndarray:
    """Both legs of the straddle valid (vectorised)."""
    rear = _leg_ok(robot, b, x_r, x_h, z_h, reach, margin)
    return rear & _leg_ok(robot, b, x_f, x_h, z_h, reach, margin)


def _swept(
    robot: RobotModel,
    b: Boundary,
    x_r: float,
    x_f: float,
    x_h: float,
    tol: float,
    zs: np.ndarray,
    reach: float,
    margin: float,
) -> np.ndarray:
    """Valid along the hip's travel, per height: the rear leg is the stance leg while the
    hip comes from behind its foot to the straddle (first crossing step), the front leg
    while it goes on past its foot (second crossing step). Clearance is not monotonic in
    the hip position, so the travel is sampled every SWEEP_STEP."""
    rear = np.arange(x_r - SWEEP_BACK, x_h + tol + 1e-9, SWEEP_STEP)
    front = np.arange(x_h - tol, x_f + SWEEP_BACK + 1e-9, SWEEP_STEP)
    # Away from the straddle the knee only needs q_min.
    lim = knee_reach(robot)
    ok_r = _leg_ok(robot, b, x_r, rear[None, :], zs[:, None], lim, margin).all(axis=1)
    ok_f = _leg_ok(robot, b, x_f, front[None, :], zs[:, None], lim, margin).all(axis=1)
    return np.asarray(ok_r & ok_f)


DeltaFn = Callable[[float], float]


def solve(problem: Problem, delta_ds: DeltaFn) -> Feasibility:
    """Minimal straddle for the problem's obstacle, or the reason it cannot be done."""
    robot, b = problem.robot, problem.boundary
    tol = problem.gait.hip_tolerance
    m = problem.gait.straddle_margin
    za = robot.ankle_height
    heel, toe = robot.foot.heel, robot.foot.toe
    x_f = b.x1 + HEEL_GAP + heel  # front heel at o4
    l_min = x_f - (b.x0 - HEEL_GAP - toe)  # rear toe at o1
    q_ds = max(robot.knee_min, problem.gait.straddle_knee_min)
    d_max = knee_reach(robot, q_ds)
    reach = robot.thigh_length + robot.shank_length
    z_floor = max(za + 0.5 * reach, b.top + 0.05)  # hip above the boundary and the knees sane

    offs = np.array([-tol, 0.0, tol]) if tol > 0 else np.array([0.0])

    def column(L: np.ndarray, zs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Validity of lengths L (nL,) at heights zs (nL, nZ), all hip offsets: (nL, nZ)."""
        delta = np.array([delta_ds(float(v)) for v in L])
        x_r = x_f - L
        x_h = x_r + delta * L
        xh = x_h[:, None, None] + offs[None, None, :]
        ok = _valid(robot, b, x_r[:, None, None], x_f, xh, zs[:, :, None], d_max, m).all(axis=2)
        return np.asarray(ok), zs, delta

    # 1) every candidate length at a few heights below the highest hip its knees allow
    #    (where valid heights lie; lower hips bend the knees into the obstacle), hip at
    #    X_hDS and +-tolerance; 2) a fine pass of lengths below the first hit; 3) per
    #    length from there on, the height column, confirmed along the hip's whole travel.
    coarse = np.arange(l_min, L_CAP + 1e-9, 8 * L_STEP)
    z_top = _z_top(robot, coarse, x_f, offs, delta_ds, d_max)
    levels = z_top[:, None] - np.arange(0.0, 0.15, 0.025)[None, :] - 1e-9
    ok_top = (column(coarse, levels)[0] & (levels > z_floor)).any(axis=1)
    if not ok_top.any():
        return _infeasible(problem, coarse, z_top > z_floor, l_min, d_max)
    j = int(np.flatnonzero(ok_top)[0])
    fine = np.arange(coarse[max(j - 1, 0)], coarse[j] + 1e-9, L_STEP)
    zt = _z_top(robot, fine, x_f, offs, delta_ds, d_max)
    ok, _, _ = column(fine, zt[:, None] - np.arange(0.0, 0.1, Z_STEP)[None, :] - 1e-9)
    hits = np.flatnonzero(ok.any(axis=1))
    lengths = list(fine[hits[0] :]) if hits.size else []
    lengths += list(np.arange(coarse[j] + L_STEP, L_CAP + 1e-9, 2 * L_STEP))
    nominal = robot.hip_height_nominal
    for L in lengths[:MAX_LENGTHS]:
        L = float(L)
        top = float(_z_top(robot, np.array([L]), x_f, offs, delta_ds, d_max)[0]) - 1e-9
        zs = np.concatenate([[nominal], np.arange(z_floor, top, Z_STEP), [top]])
        ok, _, delta = column(np.array([L]), zs[None, :])
        cand = zs[ok[0]]
        if cand.size == 0:
            continue
        # Preference: the nominal height, else the lowest; confirm in small batches.
        order = cand if cand[0] == nominal else np.sort(cand)
        x_r = x_f - L
        x_h = x_r + float(delta[0]) * L
        for i in range(0, order.size, 8):
            batch = order[i : i + 8]
            good = batch[_swept(robot, b, x_r, x_f, x_h, tol, batch, d_max, m)]
            if good.size:
                if x_r < -1e-9:  # the shortest valid straddle needs the rear foot behind 0
                    return _too_close(problem, x_r)
                z = float(good[0])
                return _report(problem, L, z, float(delta[0]), z == nominal)
    return _infeasible(problem, coarse, z_top > z_floor, l_min, d_max)


def _z_top(robot, L, x_f, offs, delta_ds, d_max):
    """Highest hip (m) with both knees >= q_min, for every hip offset, per length."""
    delta = np.array([delta_ds(float(v)) for v in L])
    h = np.maximum(delta * L, (1 - delta) * L) + np.abs(offs).max()
    return robot.ankle_height + np.sqrt(np.maximum(d_max**2 - h**2, 0.0))


def _report(problem: Problem, L: float, z: float, delta: float, standard: bool) -> Feasibility:
    robot, b = problem.robot, problem.boundary
    za = robot.ankle_height
    x_f = b.x1 + HEEL_GAP + robot.foot.heel
    x_r = x_f - L
    x_h = x_r + delta * L
    knees, clear = [], []
    for xa in (x_r, x_f):
        leg = leg_ik(robot, x_h, z, xa, za, 0.0)
        knees.append(float(leg.thigh - leg.shank))
        s = leg_segments(robot, x_h, z, leg)
        clear.append(float(segments_box_distance(s.p, s.q, b.x0, b.x1, b.top).min()))
    return Feasibility(
        feasible=True,
        reason=None,
        step_length=L,
        hip_height=z,
        rear_ankle_x=x_r,
        front_ankle_x=x_f,
        hip_x=x_h,
        delta_ds=delta,
        knee_rear=knees[0],
        knee_front=knees[1],
        clearance=min(clear),
        hip_height_raised=z > robot.hip_height_nominal + 1e-9,
        standard_height=standard,
    )


def _no(problem: Problem, reason: str) -> Feasibility:
    nan = float("nan")
    return Feasibility(False, reason, nan, nan, nan, nan, nan, nan, nan, nan, nan, False, False)


def _too_close(problem: Problem, x_r: float) -> Feasibility:
    need = math.ceil((problem.obstacle.distance - x_r) * 1000.0) / 1000.0  # mm, rounded up
    return _no(
        problem,
        f"obstacle too close: the rear foot would have to stand {-x_r:.3f} m behind the start "
        f"(x = 0); place the obstacle at least {need:.3f} m away",
    )


def _infeasible(
    problem: Problem, L: np.ndarray, reachable: np.ndarray, l_min: float, d_max: float
) -> Feasibility:
    robot, b = problem.robot, problem.boundary
    ob = problem.obstacle
    q = math.degrees(max(robot.knee_min, problem.gait.straddle_knee_min))
    hip_max = robot.ankle_height + d_max
    za = robot.ankle_height
    hip_need = max(za + 0.5 * (robot.thigh_length + robot.shank_length), b.top + 0.05)
    if hip_need >= hip_max:
        return _no(
            problem,
            f"obstacle too high for the leg length: the hip would have to stand above "
            f"{hip_need:.3f} m (5 cm over the {b.top:.3f} m high safety boundary) but with the "
            f"knees bent at least {q:.0f} deg it reaches {hip_max:.3f} m; a lower obstacle or a "
            "smaller vertical margin is needed",
        )
    if not np.any(reachable):
        span = 2.0 * math.sqrt(max(d_max**2 - (hip_need - za) ** 2, 0.0))
        return _no(
            problem,
            f"obstacle too large for the leg length: straddling it with its margins needs at "
            f"least {l_min:.3f} m between the ankles, but with the hip above {hip_need:.3f} m "
            f"(5 cm over the {b.top:.3f} m high safety boundary) and the knees bent at least "
            f"{q:.0f} deg the legs span at most {span:.3f} m; a lower or narrower obstacle, or "
            "smaller margins, are needed",
        )
    return _no(
        problem,
        f"obstacle too large for the straddle: with the hip at most {hip_max:.3f} m high "
        f"(knees >= {q:.0f} deg) every straddle up to {float(L[reachable][-1]):.3f} m puts the "
        f"rear knee or the front calf inside the safety boundary ({ob.height:.3f} m x "
        f"{ob.width:.3f} m grown to {b.top:.3f} m high); a lower or narrower obstacle, or "
        "smaller margins, are needed",
    )
