"""Constraints of the step-over NLP, posed at the nodes of the grid (5 ms samples).

At a node k the coordinates y (hip, trunk, ankles, feet) at samples k − 1, k and k + 1
are the plan's samples plus the correction there (exact linear maps of the control
points). From them, with the project's own model code evaluated on CasADi symbols
(:func:`planner.kinematics.leg_ik`, :func:`link_states`, :func:`planner.multibody.
zmp_terms`), come:

- dynamics consistency: the multibody ZMP, numerator N and denominator F_z of
  ``zmp_terms``, with link accelerations from the plan's own second differences
  (f(y[k+1]) − 2 f(y[k]) + f(y[k−1])) / T², so at a node the NLP's ZMP *is* the plan's
  (:func:`planner.multibody.multibody`) ZMP at that sample. Rows are multiplied through
  by F_z and divided by m g, so they are in metres and well conditioned:
  ``(N − p F_z) / (m g)``; F_z / (m g) ≥ ``MIN_FZ`` (no flight);
- ZMP in the support region (the stance sole, or the hull of both soles in double
  support; fixed by the gait) with a margin μ, and within ε of the ZMP reference
  (μ, ε: parameters per node, see :mod:`planner.refine.data`);
- stance feet: nothing to pose — their correction is 0 (:mod:`planner.refine.variables`);
- knee ≥ q_min and the hip, knee and ankle joint limits, on the joint angles from the
  inverse kinematics at every node. The bounds are parameters: the robot's limits,
  widened to the analytic plan's own range where the plan exceeds them (it does, by up
  to 0.27 rad at the hip: the refinement must not be infeasible from the start, and it
  never makes a joint worse);
- no foot under the floor: the swing sole's corners at a height ≥ a parameter per node;
- segment clearance, by separating lines: for every slot (node, leg piece) a line
  n·p = b with |n| ≤ 1 has every outline point p of the piece (shank polygon l1..l7,
  foot polygon) at n·p − b ≥ δ and the top corners of the safety boundary at
  n·o − b ≤ 0 (with n_z ≥ 0 the floor corners follow). Both sets are convex, so this is
  exact separation, and it is smooth in y (no min over segments); the distance is at
  least δ because |n| ≤ 1. δ is a parameter per slot: it pays for the motion between
  clearance nodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from planner.kinematics import Pose, frame_point, leg_ik, link_states, outline_world
from planner.multibody import zmp_terms
from planner.robot import G, RobotModel

# Common subexpressions of the node functions eliminated (the model code computes, e.g.,
# the pose at the middle sample twice): fewer instructions in every derivative.
NODE_CSE = True
MIN_FZ = 0.2  # F_z / (m g): the feet must keep pressing on the floor


def pose_of(robot: RobotModel, y: Sequence) -> Pose:
    """The 7-link pose from the nine coordinates by the leg inverse kinematics (leg 0 as
    "left", leg 1 as "right": the ZMP and the outlines do not depend on which is which)."""
    legs = [leg_ik(robot, y[0], y[1], y[3 + 3 * i], y[4 + 3 * i], y[5 + 3 * i]) for i in (0, 1)]
    return Pose(y[0], y[1], y[2], legs[0], legs[1])


def _link_values(robot: RobotModel, y: Sequence) -> Any:
    ls_ = link_states(robot, pose_of(robot, y))
    coms = [ls.com() for ls in ls_]
    return ca.vertcat(*[c[0] for c in coms], *[c[1] for c in coms], *[ls.phi for ls in ls_])


def zmp_function(robot: RobotModel, sample_time: float) -> ca.Function:
    """(y[k−1], y[k], y[k+1]) -> (N / (m g), F_z / (m g)) at sample k."""
    ym, y, yp = (ca.SX.sym(n, 9) for n in ("y_before", "y", "y_after"))
    sym = [[v[i] for i in range(9)] for v in (ym, y, yp)]
    f = [_link_values(robot, s) for s in sym]
    acc = (f[2] - 2 * f[1] + f[0]) / sample_time**2
    links = link_states(robot, pose_of(robot, sym[1]))
    n = len(links)
    num, den = zmp_terms(links, [(acc[i], acc[n + i], acc[2 * n + i]) for i in range(n)], G)
    mg = robot.total_mass * G
    return ca.Function(
        "zmp",
        [ym, y, yp],
        [num / mg, den / mg],
        ["y_before", "y", "y_after"],
        ["num", "den"],
        {"cse": NODE_CSE},
    )


def geometry_points(robot: RobotModel, pose: Pose) -> tuple[list, list]:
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


def geometry_function(robot: RobotModel) -> ca.Function:
    """y -> outline points (px, pz), joint angles (hip, knee, ankle of leg 0, then leg 1)
    and the sole corners' heights (heel, toe of leg 0, then leg 1)."""
    y = ca.SX.sym("y", 9)
    s = [y[i] for i in range(9)]
    pose = pose_of(robot, s)
    xs, zs = geometry_points(robot, pose)
    joints, soles = [], []
    for i, leg in enumerate((pose.left, pose.right)):
        joints += [pose.trunk - leg.thigh, leg.thigh - leg.shank, leg.shank - leg.foot]
        for px in (-robot.foot.heel, robot.foot.toe):
            soles.append(
                frame_point(s[3 + 3 * i], s[4 + 3 * i], s[5 + 3 * i], px, -robot.ankle_height)[1]
            )
    return ca.Function(
        "geometry",
        [y],
        [ca.vertcat(*xs), ca.vertcat(*zs), ca.vertcat(*joints), ca.vertcat(*soles)],
        ["y"],
        ["px", "pz", "joints", "soles"],
        {"cse": NODE_CSE},
    )


def piece_ranges(robot: RobotModel) -> list[tuple[int, int]]:
    """Index ranges of (leg, piece) outline points in the geometry function's px/pz."""
    n = (len(robot.outlines.thigh), len(robot.outlines.shank), len(robot.outlines.foot))
    out, a = [], 0
    for _leg in (0, 1):
        for k in n:
            out.append((a, a + k))
            a += k
    return out


def _cross(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def _area(pts: np.ndarray) -> float:
    x, z = pts[:, 0], pts[:, 1]
    return 0.5 * float(np.dot(x, np.roll(z, -1)) - np.dot(z, np.roll(x, -1)))


def convex_parts(poly: Any) -> list[list[int]]:
    """Vertex indices of convex polygons covering the closed polygon ``poly`` exactly (cut
    along diagonals from reflex vertices); one part when it is convex or a polyline of two
    points. A separating line is exact only for a convex set: for the shank (l1..l7, whose
    calf point l6 is reflex) one line per hull would keep the boundary out of the concave
    notch, where the analytic plan does pass the boundary's corner (measured: 1.6 cm of
    clearance rows violated by the plan itself on the paper's case)."""
    pts = np.asarray(poly, dtype=float)
    idx = list(range(len(pts)))
    return _split(pts, idx) if len(pts) > 3 else [idx]


def _split(pts: np.ndarray, idx: list[int]) -> list[list[int]]:
    sub = pts[idx]
    sign = np.sign(_area(sub))
    n = len(idx)
    reflex = [i for i in range(n) if sign * _cross(sub[i - 1], sub[i], sub[(i + 1) % n]) < -1e-12]
    if not reflex:
        return [idx]
    r = reflex[0]
    best: list[list[int]] | None = None
    for d in range(2, n - 1):
        j = (r + d) % n
        a = [idx[(r + k) % n] for k in range(d + 1)]
        b = [idx[(j + k) % n] for k in range(n - d + 1)]
        areas = [_area(pts[a]), _area(pts[b])]
        if min(sign * areas[0], sign * areas[1]) <= 0 or abs(sum(areas) - _area(sub)) > 1e-12:
            continue  # the diagonal leaves the polygon
        parts = _split(pts, a) + _split(pts, b)
        if best is None or len(parts) < len(best):
            best = parts
    if best is None:
        raise ValueError("no convex decomposition found")
    return best


def part_points(robot: RobotModel) -> list[list[np.ndarray]]:
    """Per (leg, piece), as in :func:`piece_ranges`: the indices into the geometry
    function's px/pz of each convex part's points (:func:`convex_parts`)."""
    ol = robot.outlines
    out: list[list[np.ndarray]] = []
    for a, _b in piece_ranges(robot):
        poly = (ol.thigh, ol.shank, ol.foot)[len(out) % 3]
        out.append([a + np.asarray(p) for p in convex_parts(poly)])
    return out


@dataclass(frozen=True)
class Rows:
    """Constraint rows g with bounds lbg <= g <= ubg (each a list of SX columns)."""

    g: list
    lb: list
    ub: list
    names: list = field(default_factory=list)  # (group name, row count) in order

    def add(self, expr: Any, lb: Any, ub: Any, name: str = "") -> None:
        """Rows vec(expr) (column-major) with scalar bounds or bounds of expr's shape."""
        shape = expr.shape
        expr = ca.vec(expr)
        self.g.append(expr)
        for bound, out in ((lb, self.lb), (ub, self.ub)):
            b = np.broadcast_to(np.asarray(bound, dtype=float), shape)
            out.append(b.reshape(-1, order="F"))
        self.names.append((name, expr.numel()))


def zmp_rows(num: Any, den: Any, low: Any, high: Any, rows: Rows, suffix: str = "") -> None:
    """``num``, ``den``: rows (1, n_zmp); ``low``, ``high`` (same): the ZMP's bounds at each
    node — the support region less the margin, intersected with the error bound around
    the reference (F_z > 0, so two rows carry both requirements)."""
    rows.add(den, MIN_FZ, ca.inf, "vertical force" + suffix)
    rows.add(num - low * den, 0.0, ca.inf, "zmp low" + suffix)
    rows.add(high * den - num, 0.0, ca.inf, "zmp high" + suffix)


def joint_rows(joints: Any, rows: Rows) -> None:
    """``joints`` (6, n_nodes): hip, knee, ankle of leg 0, then of leg 1, as range rows
    (their bounds, the joint limits with the knee's low one q_min, are each request's
    lbg/ubg: :func:`planner.refine.data.prepare`)."""
    for j in range(6):
        rows.add(joints[j, :], -ca.inf, ca.inf, JOINT_ROWS[j])


JOINT_ROWS = tuple(f"{name} {leg}" for leg in (0, 1) for name in ("hip", "knee", "ankle"))


def floor_rows(soles: Any, floor: Any, mask: np.ndarray, rows: Rows) -> None:
    """Sole corners (4, n_nodes) above ``floor`` (2, n_nodes) where ``mask`` (2, n_nodes)."""
    for leg in (0, 1):
        cols = np.flatnonzero(mask[leg]).tolist()
        if cols:
            h = soles[2 * leg : 2 * leg + 2, cols] - ca.repmat(floor[leg, cols], 2, 1)
            rows.add(h, 0.0, ca.inf, f"floor {leg}")


def clearance_rows(
    robot: RobotModel,
    px: Any,
    pz: Any,
    slots: Sequence,
    sep: Any,
    box: Any,
    delta: Any,
    rows: Rows,
) -> None:
    """Separating-line rows for every slot; ``sep`` is (n_slots, 3): n_x, n_z, b."""
    parts = part_points(robot)
    x0, x1, top = box[0], box[1], box[2]
    corners = ((x0, top), (x1, top))
    groups: dict[tuple[int, int, int], list[int]] = {}
    for i, s in enumerate(slots):
        groups.setdefault((s.leg, s.piece, s.part), []).append(i)
    for (leg, piece, part), idx in sorted(groups.items()):
        pts = parts[3 * leg + piece][part].tolist()
        nodes = [slots[i].node for i in idx]
        qx, qz = px[pts, nodes].T, pz[pts, nodes].T  # (k, m)
        nx, nz, off = sep[idx, 0], sep[idx, 1], sep[idx, 2]
        m = len(pts)
        name = f"clearance {leg} {piece}"
        rep = ca.repmat
        rows.add(
            rep(nx, 1, m) * qx + rep(nz, 1, m) * qz - rep(off + delta[idx], 1, m), 0.0, ca.inf, name
        )
        for ox, oz in corners:
            rows.add(off - nx * ox - nz * oz, 0.0, ca.inf, name + " corner")
        rows.add(nx * nx + nz * nz, -ca.inf, 1.0, name + " disc")
