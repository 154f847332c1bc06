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
  (μ, ε: parameters per node, see :mod:`planner.refine.driver`);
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
        "zmp", [ym, y, yp], [num / mg, den / mg], ["y_before", "y", "y_after"], ["num", "den"]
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


def zmp_rows(num: Any, den: Any, data: dict[str, Any], rows: Rows) -> None:
    """``num``, ``den``: rows (1, n_zmp); ``data``: zref, lo, hi, margin, err (same)."""
    lo, hi, mu, zref, err = (data[k] for k in ("lo", "hi", "margin", "zref", "err"))
    rows.add(den, MIN_FZ, ca.inf, "vertical force")
    rows.add(num - (lo + mu) * den, 0.0, ca.inf, "zmp support low")
    rows.add((hi - mu) * den - num, 0.0, ca.inf, "zmp support high")
    rows.add(num - (zref - err) * den, 0.0, ca.inf, "zmp error low")
    rows.add((zref + err) * den - num, 0.0, ca.inf, "zmp error high")


def joint_rows(joints: Any, limits: Any, rows: Rows) -> None:
    """``joints`` (6, n_nodes); ``limits`` (12,): low and high bound of hip, knee, ankle of
    leg 0, then of leg 1 (the knee's low bound is q_min)."""
    for j in range(6):
        name = ("hip", "knee", "ankle")[j % 3] + f" {j // 3}"
        rows.add(joints[j, :] - limits[2 * j], 0.0, ca.inf, name)
        rows.add(limits[2 * j + 1] - joints[j, :], 0.0, ca.inf, name)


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
    ranges = piece_ranges(robot)
    x0, x1, top = box[0], box[1], box[2]
    corners = ((x0, top), (x1, top))
    groups: dict[tuple[int, int], list[int]] = {}
    for i, s in enumerate(slots):
        groups.setdefault((s.leg, s.piece), []).append(i)
    for (leg, piece), idx in sorted(groups.items()):
        a, b = ranges[3 * leg + piece]
        nodes = [slots[i].node for i in idx]
        qx, qz = px[a:b, nodes].T, pz[a:b, nodes].T  # (k, m)
        nx, nz, off = sep[idx, 0], sep[idx, 1], sep[idx, 2]
        m = b - a
        name = f"clearance {leg} {piece}"
        rep = ca.repmat
        rows.add(
            rep(nx, 1, m) * qx + rep(nz, 1, m) * qz - rep(off + delta[idx], 1, m), 0.0, ca.inf, name
        )
        for ox, oz in corners:
            rows.add(off - nx * ox - nz * oz, 0.0, ca.inf, name + " corner")
        rows.add(nx * nx + nz * nz, -ca.inf, 1.0, name + " disc")
