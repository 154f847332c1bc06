"""Constraints of the step-over NLP, posed at every evaluation time of the grid.

At each evaluation time (every breakpoint and every interval midpoint of the spline,
see :mod:`planner.refine.grid`) the configuration q (and q at t ± T, or q̇ and q̈) are
exact linear maps of the control points. From them, with the project's own model code
evaluated on CasADi symbols (:func:`planner.kinematics.link_states`, :func:`leg_fk`,
:func:`planner.multibody.zmp_terms`), come:

- dynamics consistency: the multibody ZMP, numerator N and denominator F_z of
  ``zmp_terms``, with link accelerations either from the spline's own derivatives
  (forward-mode AD, a = J q̈ + (∂(J q̇)/∂q) q̇) or — the default, see
  :func:`node_function` — from the plan's second differences of the spline at t ± T.
  Rows are multiplied through by F_z and divided by m g, so they are in metres and well
  conditioned: ``(N − p F_z) / (m g)``. F_z / (m g) ≥ ``MIN_FZ`` (no flight);
- ZMP in the support region (the stance sole, or the hull of both soles in double
  support; fixed from the analytic gait) with a margin μ, and within ε of the ZMP
  reference (μ, ε: parameters, so "no worse than the analytic plan" can be asked for);
- stance feet: at every breakpoint where a foot bears weight its ankle (forward
  kinematics) is on the foothold, (x_f, ankle height), and within ``STANCE_SLIP`` of it
  at the interval midpoints; its angle is fixed to 0 by the control points (flat, and so
  the swing foot lands flat);
- knee ≥ q_min and the hip, knee and ankle joint limits: linear in the link angles, so
  they are posed on the control points, which bounds the curve at every instant
  (a B-spline lies in the convex hull of its control points). The bounds are
  parameters: the robot's limits, widened to the analytic plan's own range where the
  plan exceeds them (it does, by up to 0.27 rad at the hip: the refinement must not be
  infeasible from the start, and it never makes a joint worse);
- no foot under the floor: the swing sole's corners z ≥ ``FLOOR_MARGIN`` away from
  lift-off and touch-down, ≥ 0 near them;
- segment clearance, by separating lines: for every slot (time, leg piece) a line
  n·p = b with |n| ≤ 1 has every outline point p of the piece (thigh segment, shank
  polygon l1..l7, foot polygon) at n·p − b ≥ δ and the corners of the safety boundary
  at n·o − b ≤ 0 (o2, o3; with n_z ≥ 0 the floor corners o1, o4 follow). Both sets are
  convex, so this is exact separation, and it is smooth in q (no min over segments);
  the distance is at least δ because |n| ≤ 1.
  δ is a parameter per slot (``CLEARANCE_TIGHTENING`` where the analytic plan has room
  for it): it pays for the curve moving between evaluation times.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from planner.kinematics import LegAngles, Pose, leg_fk, link_states, outline_world
from planner.multibody import zmp_terms
from planner.refine.variables import leg_coords
from planner.robot import G, RobotModel

MIN_FZ = 0.2  # F_z / (m g): the feet must keep pressing on the floor
CLEARANCE_TIGHTENING = 0.006  # m, δ: clearance at nodes, 5 ms samples keep > 0 (measured)
# m: a stance ankle may be this far from its foothold at interval midpoints. Equalities
# there as well would over-determine the hip (2n + 1 conditions per angle on n + 4 control
# points); with none, the optimiser used the slip between breakpoints (0.5 mm) to shape the
# ZMP (measured). The output keeps the solution's feet, so this bounds the real slip.
STANCE_SLIP = 2e-5

ZMP_TIGHTENING = 0.002
# m: swing sole corners this high at the nodes (a corner skimming the floor dipped 1 mm
# between nodes, measured), except within FLOOR_END of lift-off and touch-down, where the
# sole leaves and meets the floor flat and moves slowly.
FLOOR_MARGIN = 0.002
FLOOR_END = 0.1  # s  # m, the ZMP margin and error bounds are tightened at nodes by this


NODE_OUTPUTS = (
    "num",  # ZMP numerator / (m g), m
    "den",  # F_z / (m g), -
    "ankle",  # (4,) ankle x, z of leg 0, then of leg 1, m
    "px",  # (2 * n_points,) outline points x: thigh, shank, foot of leg 0, then leg 1, m
    "pz",  # (2 * n_points,) outline points z, m
)


def pose_of(q: Sequence) -> Pose:
    """The 7-link pose from the nine coordinates (leg 0 as "left", leg 1 as "right": the
    ZMP and the outlines do not depend on which side is which)."""
    return Pose(q[0], q[1], q[2], LegAngles(q[3], q[4], q[5]), LegAngles(q[6], q[7], q[8]))


def outline_points(robot: RobotModel, pose: Pose) -> tuple[list, list]:
    """World outline points of both legs (thigh, shank, foot of leg 0, then of leg 1)."""
    links = link_states(robot, pose)
    xs: list = []
    zs: list = []
    ol = robot.outlines
    for leg in (0, 1):
        thigh, shank, foot = links[1 + 3 * leg : 4 + 3 * leg]
        for ls, poly in ((thigh, ol.thigh), (shank, ol.shank), (foot, ol.foot)):
            for px, pz in outline_world(ls, poly):
                xs.append(px)
                zs.append(pz)
    return xs, zs


def piece_ranges(robot: RobotModel) -> list[tuple[int, int]]:
    """Index ranges of (leg, piece) outline points in the node function's px/pz."""
    n = (len(robot.outlines.thigh), len(robot.outlines.shank), len(robot.outlines.foot))
    out, a = [], 0
    for _leg in (0, 1):
        for k in n:
            out.append((a, a + k))
            a += k
    return out


def node_function(robot: RobotModel, sample_time: float | None = None) -> ca.Function:
    """ZMP terms, ankles and outline points at one instant, from

    - (q, q̇, q̈) when ``sample_time`` is None: link accelerations by differentiating the
      link CoMs and angles along the spline, a = J q̈ + (∂(J q̇)/∂q) q̇ (forward-mode AD);
    - (q(t), q(t − T), q(t + T)) otherwise: link accelerations by the plan's own second
      differences, (f(q(t + T)) − 2 f(q(t)) + f(q(t − T))) / T², so that at a node on a
      sample the NLP's ZMP *is* the plan's (planner.multibody.multibody) ZMP there.
    """
    q = ca.SX.sym("q", 9)
    a1 = ca.SX.sym("a1", 9)
    a2 = ca.SX.sym("a2", 9)
    pose = pose_of([q[i] for i in range(9)])
    links = link_states(robot, pose)

    def link_values(p: Pose) -> ca.SX:
        ls_ = link_states(robot, p)
        coms = [ls.com() for ls in ls_]
        return ca.vertcat(*[c[0] for c in coms], *[c[1] for c in coms], *[ls.phi for ls in ls_])

    f = link_values(pose)
    if sample_time is None:
        fd = ca.jtimes(f, q, a1)
        acc = ca.jtimes(fd, q, a1) + ca.jtimes(f, q, a2)
        names = ["q", "qd", "qdd"]
    else:
        fm = link_values(pose_of([a1[i] for i in range(9)]))
        fp = link_values(pose_of([a2[i] for i in range(9)]))
        acc = (fp - 2 * f + fm) / sample_time**2
        names = ["q", "q_before", "q_after"]
    n = len(links)
    acc_t = [(acc[i], acc[n + i], acc[2 * n + i]) for i in range(n)]
    num, den = zmp_terms(links, acc_t, G)
    mg = robot.total_mass * G
    ankles = []
    for leg in (pose.left, pose.right):
        _, ankle = leg_fk(robot, pose.hip_x, pose.hip_z, leg)
        ankles += list(ankle)
    xs, zs = outline_points(robot, pose)
    outs = [num / mg, den / mg, ca.vertcat(*ankles), ca.vertcat(*xs), ca.vertcat(*zs)]
    return ca.Function("node", [q, a1, a2], outs, names, list(NODE_OUTPUTS))


@dataclass(frozen=True)
class Rows:
    """Constraint rows g with bounds lbg <= g <= ubg (each a list of SX columns)."""

    g: list
    lb: list
    ub: list
    names: list = field(default_factory=list)  # (group name, row count) in order

    def add(self, expr, lb: Any, ub: Any, name: str = "") -> None:
        """Rows vec(expr) (column-major) with scalar bounds or bounds of expr's shape."""
        shape = expr.shape
        expr = ca.vec(expr)
        self.g.append(expr)
        for bound, out in ((lb, self.lb), (ub, self.ub)):
            b = np.broadcast_to(np.asarray(bound, dtype=float), shape)
            out.append(b.reshape(-1, order="F"))
        self.names.append((name, expr.numel()))


@dataclass(frozen=True)
class NodeData:
    """Symbolic per-node parameters (each an SX column of length n_eval unless noted)."""

    lo: ca.SX  # m, support region lower end
    hi: ca.SX  # m, support region upper end
    margin: ca.SX  # m, μ
    zref: ca.SX  # m, ZMP reference
    err: ca.SX  # m, ε
    box: ca.SX  # (3,) x0, x1, top of the safety boundary, m
    delta: ca.SX  # (n_slots,) δ per clearance slot, m
    foothold: ca.SX  # (2, n_eval) ankle x of each leg's foothold, m (used in support)


def _rep(col: ca.SX, m: int) -> ca.SX:
    return ca.repmat(col, 1, m)


def node_rows(
    robot: RobotModel,
    out: dict[str, ca.SX],
    data: NodeData,
    swing_mask: np.ndarray,
    stance_mask: np.ndarray,
    slip_mask: np.ndarray,
    floor_margin: np.ndarray,
    rows: Rows,
) -> None:
    """ZMP, stance and floor rows; ``out`` holds the node outputs, one column per
    evaluation time; ``swing_mask`` (2, n_eval): the leg swings (open phase);
    ``stance_mask`` (2, n_eval): a breakpoint where the leg bears weight (equality);
    ``slip_mask``: an interval midpoint where it does (within ``STANCE_SLIP``);
    ``floor_margin`` (2, n_eval): height the swing sole's corners keep there, m."""
    num, den = out["num"].T, out["den"].T
    rows.add(den, MIN_FZ, ca.inf, "vertical force")
    rows.add(num - (data.lo + data.margin) * den, 0.0, ca.inf, "zmp support low")
    rows.add((data.hi - data.margin) * den - num, 0.0, ca.inf, "zmp support high")
    rows.add(num - (data.zref - data.err) * den, 0.0, ca.inf, "zmp error low")
    rows.add((data.zref + data.err) * den - num, 0.0, ca.inf, "zmp error high")
    ranges = piece_ranges(robot)
    for leg in (0, 1):
        for mask, tol, kind in ((stance_mask, 0.0, "stance"), (slip_mask, STANCE_SLIP, "slip")):
            cols = np.flatnonzero(mask[leg]).tolist()
            if cols:
                x = out["ankle"][2 * leg, cols] - data.foothold[leg, cols]
                rows.add(x, -tol, tol, f"{kind} x {leg}")
                # A symmetric band: a one-sided one (never under the floor), an equality, or
                # the band lifted above the floor all made Ipopt crawl (measured); the output
                # lifts a stance sole that dips under the floor back onto it instead.
                z = out["ankle"][2 * leg + 1, cols] - robot.ankle_height
                rows.add(z, -tol, tol, f"{kind} z {leg}")
        a, b = ranges[3 * leg + 2]
        cols = np.flatnonzero(swing_mask[leg]).tolist()
        if cols:
            m = np.broadcast_to(floor_margin[leg, cols], (b - a, len(cols)))
            rows.add(out["pz"][a:b, cols], m, ca.inf, f"floor {leg}")


def joint_rows(
    robot: RobotModel, C: ca.SX, rows_range: np.ndarray, limits: ca.SX, rows: Rows
) -> None:
    """Knee ≥ q_min and joint limits on the control points ``rows_range`` of C (n_ctrl, 9);
    linear, and by the convex hull property they hold along the whole curve. ``limits``
    (12,): low and high bound of hip, knee, ankle of leg 0, then of leg 1 (parameters:
    the robot's limits, widened to the analytic plan's own range where that exceeds
    them, so the refinement never makes a joint worse than the plan it starts from)."""
    r = rows_range.tolist()
    trunk = C[r, 2]
    for leg in (0, 1):
        th, sh, ft = (C[r, k] for k in leg_coords(leg))
        for i, (name, v) in enumerate((("hip", trunk - th), ("knee", th - sh), ("ankle", sh - ft))):
            lo, hi = limits[6 * leg + 2 * i], limits[6 * leg + 2 * i + 1]
            rows.add(v - lo, 0.0, ca.inf, f"{name} {leg}")
            rows.add(hi - v, 0.0, ca.inf, f"{name} {leg}")


def clearance_rows(
    robot: RobotModel,
    out: dict[str, ca.SX],
    slots: Sequence,
    sep: ca.SX,
    data: NodeData,
    rows: Rows,
) -> None:
    """Separating-line rows for every slot; ``sep`` is (n_slots, 3): n_x, n_z, b."""
    ranges = piece_ranges(robot)
    x0, x1, top = data.box[0], data.box[1], data.box[2]
    # o2 and o3 only: with n_z ≥ 0 (a bound on the variable; a leg is never under the
    # obstacle) the floor corners o1, o4 lie on the same side as the top ones.
    corners = ((x0, top), (x1, top))
    # Group slots by (leg, piece) so each group is one dense block of rows.
    groups: dict[tuple[int, int], list[int]] = {}
    for i, s in enumerate(slots):
        groups.setdefault((s.leg, s.piece), []).append(i)
    for (leg, piece), idx in sorted(groups.items()):
        a, b = ranges[3 * leg + piece]
        nodes = [slots[i].node for i in idx]
        px = out["px"][a:b, nodes].T  # (k, m)
        pz = out["pz"][a:b, nodes].T
        nx, nz, off = sep[idx, 0], sep[idx, 1], sep[idx, 2]
        m = b - a
        d = data.delta[idx]
        name = f"clearance {leg} {piece}"
        rows.add(_rep(nx, m) * px + _rep(nz, m) * pz - _rep(off + d, m), 0.0, ca.inf, name)
        for ox, oz in corners:
            rows.add(off - nx * ox - nz * oz, 0.0, ca.inf, name + " corner")
        rows.add(nx * nx + nz * nz, -ca.inf, 1.0, name + " disc")
