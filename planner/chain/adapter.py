"""The online collision-free trajectory adapter (paper §IV.C, eqs. 7-9, Fig. 6).

Per phase of a crossing swing (lift-off→P1, P1→P2, P2→touch-down) the ankle X and Z
are refitted by 6th-order polynomials: first on the base polynomial (position,
velocity, acceleration at both ends and one position in between). At each sample n the
adapter looks ``n_cd − n`` samples ahead; when the leg outline at n_cd meets the safety
boundary, the intersection point s must move by δs to leave it, the ankle by
δp = J_p J_s⁻¹ δs (eqs. 8-9: the swing leg's Jacobians, the hip held), and the
polynomial is refitted (eq. 7) with begin conditions at t_n from the previous
polynomial, end conditions of the base polynomial at the phase end, and the position
P(t_ncd) + δp in between. Corrections are thus remembered from sample to sample.

Samples at which nothing is predicted leave the polynomial unchanged (a refit on its
own values reproduces it exactly), so instead of visiting every sample in Python the
adapter evaluates the current polynomial on the whole remaining phase at once and jumps
to the first sample whose prediction collides: the same corrections, one numpy call per
correction. δs: the shortest exit of the penetrating leg part — backwards or up while
the foot is still in front of the obstacle, up over the top, forwards or up once past it.
The same mechanism keeps the swing leg within reach (knee bent at least q_min, and not
folded past the knee limit: the ankle moves along the hip-ankle line) and the sole above
the floor (the ankle lifted), and, when the request enforces the hip's range
(``hip_range``), the hip within it (the thigh turned back, eq. 8b with δQ_k = 0; off by
default: the trailing leg can need more extension than HRP-2 has, see the README). The
foot is turned with the shank where the ankle limits need it (planner.robot.limits). The
adapter also skips, without evaluating the phase again, samples
it cannot correct (no room for a bump, no exit, the acceleration budget spent): they
change nothing, so the violations found ahead of them still stand.
Jacobians are written for our absolute angles (eq. 8 is the same relation with the
paper's angles measured from the horizontal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.chain.feasibility import knee_reach
from planner.chain.polynomials import Condition, Poly, fit
from planner.chain.swing import Swing
from planner.robot.collision import Boundary, leg_hits_box, leg_segments
from planner.robot.kinematics import LegAngles, leg_ik
from planner.robot.limits import foot_within_ankle_limits, sole_height, thigh_excess
from planner.robot.model import RobotModel

LOOKAHEAD = 0.1  # s, n_cd − n: half the width of a correction
MIN_HALF = 4  # samples: a narrower correction would need too large accelerations
FLOOR_TOL = 1e-6  # m, a sole this far under the floor counts as under it
FREE_RISE = 0.002  # m, ankle rise above its resting height from which the foot may turn
LIMIT_MARGIN = 0.02  # rad, kept inside the hip's range by a correction
MAX_RETRIES = 5  # corrections of one sample that still collides
DAMPING = 0.05  # m, of the damped inverse of J_s
EXIT_MARGIN = 0.004  # m, how far past the boundary a correction aims
MAX_ACC = 8.0  # m/s², peak ankle acceleration a single correction may add
MAX_ACC_TOTAL = 15.0  # m/s², and all corrections together, anywhere
MAX_SHIFT = 0.03  # m, largest single ankle correction (eq. 9 is a linearisation)
PASSES = 3
MAX_CORRECTIONS = 400  # per phase; a bound, not a tuning knob


@dataclass(frozen=True)
class Adapted:
    x: np.ndarray  # m, ankle x over the swing samples
    z: np.ndarray  # m, ankle z (without ΔZ_h)
    corrections: int
    pitch: np.ndarray  # rad, the foot angle, turned where the ankle limits need it


def _refit(
    t0: float, t1: float, begin: tuple[float, float, float], end: Poly, tm: float, pm: float
) -> Poly:
    conds = [Condition(t0, i, begin[i]) for i in range(3)]
    conds += [Condition(t1, i, float(end(t1, i))) for i in range(3)]
    return fit(t0, t1, [*conds, Condition(tm, 0, pm)])


def _clip_to_box(
    p: np.ndarray, q: np.ndarray, b: Boundary
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Liang-Barsky: parameter range [ta, tb] of each segment inside the box, and a mask."""
    d = q - p
    ta = np.zeros(p.shape[0])
    tb = np.ones(p.shape[0])
    for axis, lo, hi in ((0, b.x0, b.x1), (1, 0.0, b.top)):
        dd = d[:, axis]
        with np.errstate(divide="ignore", invalid="ignore"):
            t_lo = (lo - p[:, axis]) / dd
            t_hi = (hi - p[:, axis]) / dd
        par = np.abs(dd) < 1e-15
        inside = (p[:, axis] >= lo) & (p[:, axis] <= hi)
        t_enter = np.where(par, np.where(inside, 0.0, 2.0), np.minimum(t_lo, t_hi))
        t_exit = np.where(par, np.where(inside, 1.0, -1.0), np.maximum(t_lo, t_hi))
        ta = np.maximum(ta, t_enter)
        tb = np.minimum(tb, t_exit)
    return ta, tb, tb >= ta


def ankle_shift(
    robot: RobotModel, b: Boundary, hip: tuple[float, float], leg: LegAngles, phase: int
) -> np.ndarray | None:
    """δp (m) that moves the leg's deepest penetrating point out (eqs. 8-9), or None."""
    s = leg_segments(robot, hip[0], hip[1], leg)
    ta, tb, m = _clip_to_box(s.p, s.q, b)
    if not m.any():
        return None
    idx = np.flatnonzero(m)
    tt = np.concatenate([ta[idx], tb[idx]])
    seg = np.concatenate([idx, idx])
    pts = s.p[seg] + tt[:, None] * (s.q[seg] - s.p[seg])
    local = s.local_p[seg] + tt[:, None] * (s.local_q[seg] - s.local_p[seg])
    exits = []  # (|δs|, δs, point index)
    if phase == 0:  # still in front: back towards the near face
        i = int(np.argmax(pts[:, 0]))
        exits.append((b.x0 - EXIT_MARGIN - pts[i, 0], 0, i))
    i = int(np.argmin(pts[:, 1]))  # up over the top, in every phase
    exits.append((b.top + EXIT_MARGIN - pts[i, 1], 1, i))
    if phase == 2:  # already past: on towards the far face
        i = int(np.argmin(pts[:, 0]))
        exits.append((b.x1 + EXIT_MARGIN - pts[i, 0], 0, i))
    amount, axis, i = min(exits, key=lambda e: abs(e[0]))
    ds = np.zeros(2)
    ds[axis] = amount
    link = int(s.link[seg[i]])
    if link == 2:  # the foot moves rigidly with the ankle (its pitch is planned apart)
        return ds
    lu, ll = robot.thigh_length, robot.shank_length
    ft, fs = float(leg.thigh), float(leg.shank)
    Jp = np.array([[lu * np.cos(ft), ll * np.cos(fs)], [lu * np.sin(ft), ll * np.sin(fs)]])
    px, pz = local[i]
    if link == 1:  # shank point: moves with both angles
        Js = np.array(
            [
                [lu * np.cos(ft), -np.sin(fs) * px - np.cos(fs) * pz],
                [lu * np.sin(ft), np.cos(fs) * px - np.sin(fs) * pz],
            ]
        )
    else:  # thigh point: only the thigh angle moves it
        Js = np.array(
            [[-np.sin(ft) * px - np.cos(ft) * pz, 0.0], [np.cos(ft) * px - np.sin(ft) * pz, 0.0]]
        )
    # J_s is near-singular for points close to the knee (the knee cap) or on the thigh:
    # a damped inverse keeps δq, and so δp, bounded where eq. 9 would blow up.
    dq = Js.T @ np.linalg.solve(Js @ Js.T + DAMPING**2 * np.eye(2), ds)
    return Jp @ dq


def bump(s: np.ndarray) -> np.ndarray:
    """The eq. 7 correction on [t_n, t_e] with the collision time at its middle.

    Refitting a 6th-order polynomial with position, velocity and acceleration of the
    previous one at both t_n and t_e and P(t_cd) + δp in between changes it by exactly
    Δ(t) = δp · 64 s³ (1 − s)³, s = (t − t_n)/(t_e − t_n): the corrections are these bumps,
    added to the trajectory (so every later prediction sees, and remembers, them)."""
    s = np.clip(s, 0.0, 1.0)
    return 64.0 * s**3 * (1.0 - s) ** 3


def adapt(
    robot: RobotModel,
    b: Boundary,
    swing: Swing,
    t: np.ndarray,
    hip_x: np.ndarray,
    hip_z: np.ndarray,
    lift: np.ndarray,
    seed: tuple[np.ndarray, np.ndarray] | None = None,
    hip_range: bool = False,
    lateral: np.ndarray | None = None,
) -> Adapted:
    """Run the adapter over one swing. ``t``, ``hip_*`` and ``lift`` (ΔZ_h added to the
    ankle, eq. 6c) are the samples of the swing span [t_lift, t_land]. ``seed``: the
    corrections of an earlier run, added to the base polynomials first. ``hip_range``:
    samples whose hip (trunk upright) leaves its range are corrected too. ``lateral``
    (m, per sample): the leg's lateral hip-ankle offset in 3-D
    (:func:`planner.chain.lateral.leg_offsets`), which shortens its sagittal reach."""
    T = float(t[1] - t[0])
    n_of = [round((tk - t[0]) / T) for tk in swing.times]
    n_of[-1] = len(t) - 1
    ahead = max(MIN_HALF, round(LOOKAHEAD / T))
    pitch = swing.pitch(t)
    X, Z = swing.ankle(t, hip_x, hip_z - lift)
    if seed is not None and seed[0].shape == X.shape:
        X, Z = X + seed[0], Z + seed[1]
    X0, Z0 = X.copy(), Z.copy()
    # The foot may turn (planner.robot.limits) once its sole is off the floor: it rests flat at
    # lift-off and touch-down and leaves and meets the floor vertically (rest conditions).
    free = Z + lift - robot.ankle_height > FREE_RISE
    free[[0, -1]] = False
    reach = np.full(t.shape, knee_reach(robot))
    if lateral is not None:  # the leg's plane is tilted: its sagittal projection is shorter
        reach = np.sqrt(np.maximum(reach**2 - lateral**2, 0.0))
    fold = knee_reach(robot, robot.joint_limits.knee[1])
    total = 0
    # Later passes start again from each phase's beginning: a correction of one
    # constraint (reach) can create a violation of the other (clearance) earlier on.
    # A pass that corrected nothing leaves the next one nothing to do: stop there.
    before_pass = 0
    for k_pass, p in [(k, p) for k in range(PASSES) for p in range(3)]:
        if p == 0 and k_pass > 0:
            if total == before_pass:
                break
            before_pass = total
        n0, n1, online = n_of[p], n_of[p + 1], k_pass == 0
        n_last, start, retries, last_c = n0, n0 + 1, 0, -1
        ev0 = -1  # first sample of the evaluation below; -1: a correction made it stale
        for _ in range(MAX_CORRECTIONS):
            if start >= n1:
                break
            if ev0 < 0:
                # The rest of the phase under the current polynomial. Samples the loop
                # skips leave it unchanged: it is evaluated again only after a correction.
                ev0 = start
                sl = slice(start, n1)
                az = Z[sl] + lift[sl]
                leg = leg_ik(robot, hip_x[sl], hip_z[sl], X[sl], az, pitch[sl], clip=True)
                dist = np.hypot(X[sl] - hip_x[sl], az - hip_z[sl])
                # Out of reach (knee straighter than q_min) or folded past the knee
                # limit: distances from the hip, fixed by moving the ankle along that line.
                far = np.maximum(dist - reach[sl], fold - dist)
                pe = foot_within_ankle_limits(robot, leg.shank, pitch[sl], T, free[sl])
                leg = LegAngles(leg.thigh, leg.shank, pe)
                low = sole_height(robot, X[sl], az, pe)
                bad = leg_hits_box(robot, hip_x[sl], hip_z[sl], leg, b) | (far > 0.0)
                bad |= low < -FLOOR_TOL
                if hip_range:  # the trunk upright: the hip joint is −thigh
                    thigh = thigh_excess(robot, 0.0, leg.thigh)
                    bad |= thigh != 0.0
                hits = ev0 + np.flatnonzero(bad)
            ahead_hits = hits[hits >= start]
            if ahead_hits.size == 0:
                break
            c = int(ahead_hits[0])
            retries = retries + 1 if c == last_c else 0
            last_c = c
            # The first pass is the online adapter: a refit starts no earlier than the
            # previous one (the past is executed). Later passes repair what it left, as
            # the planner may (it knows the whole buffer): wider corrections on a retry.
            # Corrections end inside the swing; they may reach a little past P1/P2 (clear
            # with a margin) when the violation sits right before them.
            lo = n_last + 1 if online else n_of[0] + 1
            h = min(ahead * (1 + (0 if online else retries)), c - lo, n_of[3] - c)
            if h < MIN_HALF or retries > MAX_RETRIES:
                start = c + 1
                continue
            k = c - ev0
            phase = int(np.searchsorted(n_of[1:3], c, side="right"))
            if far[k] > 0.0:  # pull the ankle towards the hip, or push it away
                u = np.array([hip_x[c] - X[c], hip_z[c] - az[k]])
                sign = 1.0 if dist[k] > reach[c] else -1.0
                dp = sign * u / np.hypot(*u) * (far[k] + EXIT_MARGIN)
            elif hip_range and thigh[k] != 0.0:
                # hip out of range: turn the thigh back (eq. 8b, δQ_k = 0)
                ft = float(leg.thigh[k])
                lu = robot.thigh_length
                dq = float(thigh[k]) + np.sign(float(thigh[k])) * LIMIT_MARGIN
                dp = np.array([lu * np.cos(ft), lu * np.sin(ft)]) * dq
            elif low[k] < -FLOOR_TOL:  # a toe or heel under the floor: lift the ankle
                dp = np.array([0.0, -float(low[k]) + EXIT_MARGIN])
            else:
                legc = LegAngles(leg.thigh[k], leg.shank[k], leg.foot[k])
                dp = ankle_shift(robot, b, (float(hip_x[c]), float(hip_z[c])), legc, phase)
            if dp is None:
                start = c + 1
                continue
            # A bump of half-width h samples peaks at |δp| · 24 / (2 h T)² of acceleration:
            # bound it, or a late, narrow correction would wreck the ZMP.
            # Corrections stack (retries, passes): the budget is for their sum.
            span = slice(c - h, c + h + 1)
            used = _acc(X[span] - X0[span], Z[span] - Z0[span], T)
            room = MAX_ACC_TOTAL - used
            cap = min(MAX_SHIFT, min(MAX_ACC, room) * (2 * h * T) ** 2 / 24.0)
            if cap <= 1e-5:
                start = c + 1
                continue
            dp *= min(1.0, cap / max(float(np.hypot(*dp)), 1e-12))
            shape = bump((np.arange(c - h, c + h + 1) - (c - h)) / (2.0 * h))
            X[span] += dp[0] * shape
            Z[span] += dp[1] * shape
            n_last = c - h
            total += 1
            start, ev0 = c, -1  # check the corrected sample again
    az = Z + lift
    leg = leg_ik(robot, hip_x, hip_z, X, az, pitch, clip=True)
    return Adapted(X, Z, total, foot_within_ankle_limits(robot, leg.shank, pitch, T, free))


def _acc(dx: np.ndarray, dz: np.ndarray, T: float) -> float:
    """Peak acceleration (m/s²) of a sampled correction."""
    if dx.size < 3:
        return 0.0
    return float(np.hypot(np.diff(dx, 2), np.diff(dz, 2)).max()) / (T * T)
