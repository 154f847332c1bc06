"""The executable-motion problem's rows at one node, as small CasADi SX functions.

Each row is posed at a 5 ms sample k of the window from the nine coordinates
y = (hip x, hip z, trunk pitch, ankle x, ankle z, foot angle of the first leg, the same
of the second) at the samples it needs, with the planner's own kinematics (written once,
evaluated here on symbols) and the checks' own finite differences, so that a row at a
node *is* the check at that sample:

- limit rows (:func:`limit_block`, from y[k-1], y[k], y[k+1]): the multibody ZMP of
  §III (numerator − bound · denominator, over m g: rows in metres), the six joint angles,
  their speeds by central differences and their torques by the inverse dynamics of
  :mod:`planner.robot.dynamics` (as shares of the limits), and each leg's hip-ankle distance²
  (reach); its cost: the joint speeds² and the swing ankles' lift²;
- clearance rows (:func:`clearance_block`, from y[k]): n · p − b per chosen outline
  point p and separating line (n, b) of the safety boundary (parameters);
- floor rows (:func:`floor_block`, from y[k]): the heel and toe heights of both soles.

A block is (z, p, r) -> (rows, cost): z the coordinates it reads, p its per-node
parameters, r the robot's numbers and the sample time (:func:`numbers`, the same at every
node). The robot enters only through r, so one built block serves every robot
(issue 26): HRP-2, Talos and any URDF robot evaluate the same functions. A robot without
speed or torque limits gives 0 as their inverses, and those rows read 0 (within bounds).
:mod:`planner.optimisation.nlp` maps the blocks over their nodes and takes their
derivatives once, per node.
"""

from __future__ import annotations

import types
from typing import Any, cast

import casadi as ca
import numpy as np

from planner.robot.dynamics import leg_joint_torques
from planner.robot.kinematics import Pose, joints_from_angles, leg_ik, link_states
from planner.robot.model import G, JointCaps, Link, Links, RobotModel
from planner.robot.multibody import zmp_terms

JOINTS = ("hip", "knee", "ankle")
# Leg outline parts, and how many of each part's points a clearance row holds per node
# (those nearest the separating line in the current motion: parameters).
PARTS = ("thigh", "shank", "foot")
POINTS_PER_PART = (1, 2, 2)
N_POINTS = 2 * sum(POINTS_PER_PART)  # per clearance node, both legs


LINKS = ("trunk", "thigh", "shank", "foot")
# The layout of r (:func:`numbers`): what the rows read of a robot, then the sample time
# and the cost's weights.
NUMBERS = (
    "thigh_length",
    "shank_length",
    "ankle_height",
    "heel",
    "toe",
    *(f"{n}_{q}" for n in LINKS for q in ("mass", "com_x", "com_z", "inertia")),
    *(f"1/{kind}_{j}" for kind in ("speed", "torque") for j in JOINTS),
    "T",
    "w_speed dt",
    "w_lift dt",
)
N_NUMBERS = len(NUMBERS)


def numbers(robot: RobotModel, T: float, w_speed: float, w_lift: float, dt: float) -> np.ndarray:
    """r: the robot's numbers the rows read (m, kg, kg m², 1/(rad/s), 1/(N m); a limit the
    robot does not give: 0), the sample time T (s) and the cost weights times the time a
    limit node stands for, dt (s), in the order of NUMBERS."""
    ln = robot.links
    out = [robot.thigh_length, robot.shank_length, robot.ankle_height]
    out += [robot.foot.heel, robot.foot.toe]
    for name in LINKS:
        link: Link = getattr(ln, name)
        out += [link.mass, link.com[0], link.com[1], link.inertia]
    for caps in (robot.speed_limits, robot.torque_limits):
        out += [0.0 if caps is None else 1.0 / getattr(caps, j) for j in JOINTS]
    out += [T, w_speed * dt, w_lift * dt]
    return np.asarray(out, dtype=float)


def symbolic_robot(r: Any) -> RobotModel:
    """A stand-in for a RobotModel whose numbers are the entries of r (:data:`NUMBERS`):
    what the planner's kinematics, multibody ZMP and inverse dynamics read of a robot,
    as symbols. Those functions only do arithmetic on the numbers (no branches), so the
    same code builds the rows of any robot; validation is the numeric model's (the cast
    says so to the type checker)."""
    links = [Link(r[5 + 4 * i], (r[6 + 4 * i], r[7 + 4 * i]), r[8 + 4 * i]) for i in range(4)]
    ln = Links(*links)
    mass = links[0].mass + 2 * (links[1].mass + links[2].mass + links[3].mass)
    stand_in = types.SimpleNamespace(
        name="symbolic",
        thigh_length=r[0],
        shank_length=r[1],
        ankle_height=r[2],
        foot=types.SimpleNamespace(heel=r[3], toe=r[4]),
        links=ln,
        total_mass=mass,
        speed_limits=JointCaps(*(r[21 + i] for i in range(3))),  # inverses
        torque_limits=JointCaps(*(r[24 + i] for i in range(3))),
    )
    return cast(RobotModel, stand_in)


def pose_of(robot: RobotModel, y: Any, clip: bool = False) -> Pose:
    """The 7-link pose of the coordinates y (legs: first as ``left``, second as ``right``);
    ``clip`` solves a numeric leg out of reach at its reach (a warm start may be)."""
    legs = [
        leg_ik(robot, y[0], y[1], y[3 + 3 * i], y[4 + 3 * i], y[5 + 3 * i], clip=clip)
        for i in (0, 1)
    ]
    return Pose(y[0], y[1], y[2], legs[0], legs[1])


def _joints(pose: Pose) -> list[Any]:
    """The six joint angles (the first leg's hip, knee, ankle, then the second's)."""
    out = []
    for leg in (pose.left, pose.right):
        j = joints_from_angles(pose.trunk, leg)
        out += [j.hip, j.knee, j.ankle]
    return out


def limit_block() -> tuple[ca.Function, list[str]]:
    """(z = y[k-1], y[k], y[k+1]; p = shares a1, b1, a2, b2, support lo, hi; r) -> rows, cost.

    Each leg's share of the ground reaction is a + b · ZMP (1 on a lone stance foot, the
    ZMP's position between the ankles in double support). Rows: ZMP − lo and hi − ZMP
    (times the vertical force over m g), joints (rad), speeds over their limits,
    torques over their limits (0 where the robot gives none), reach (m²).
    Cost: w_speed q̇² dt + w_lift (ankle heights above rest)² dt, dt the time the node
    stands for: smooth joints, and swing feet no higher than the rows need (a stance
    ankle's term is a constant)."""
    z = ca.SX.sym("z", 27)
    p = ca.SX.sym("p", 6)
    r = ca.SX.sym("r", N_NUMBERS)
    robot = symbolic_robot(r)
    T, w_speed, w_lift = r[N_NUMBERS - 3], r[N_NUMBERS - 2], r[N_NUMBERS - 1]
    ys = [z[9 * d : 9 * d + 9] for d in range(3)]
    poses = [pose_of(robot, y) for y in ys]
    links = [link_states(robot, ps) for ps in poses]
    acc = []
    for i in range(7):
        c = [links[d][i].com() for d in range(3)]
        phi = [links[d][i].phi for d in range(3)]
        acc.append(
            tuple(
                (v[2] - 2 * v[1] + v[0]) / (T * T)
                for v in ([c[d][0] for d in range(3)], [c[d][1] for d in range(3)], phi)
            )
        )
    num, den = zmp_terms(links[1], acc)
    mg = robot.total_mass * G
    zmp = num / den
    q = [_joints(ps) for ps in poses]
    speed = [(q[2][j] - q[0][j]) / (2 * T) for j in range(6)]
    rows = [(num - p[4] * den) / mg, (p[5] * den - num) / mg, *q[1]]
    labels = ["zmp", "zmp"] + ["joint range"] * 6
    inv_speed, inv_torque = robot.speed_limits, robot.torque_limits  # see symbolic_robot
    assert inv_speed is not None and inv_torque is not None
    rows += [speed[j] * getattr(inv_speed, JOINTS[j % 3]) for j in range(6)]
    labels += ["joint speed"] * 6
    tau = leg_joint_torques(robot, links[1], acc, zmp, (p[0] + p[1] * zmp, p[2] + p[3] * zmp))
    rows += [
        tau[f"{side}_{j}"] * getattr(inv_torque, j) for side in ("left", "right") for j in JOINTS
    ]
    labels += ["joint torque"] * 6
    y = ys[1]
    rows += [(y[3 + 3 * i] - y[0]) ** 2 + (y[4 + 3 * i] - y[1]) ** 2 for i in (0, 1)]
    labels += ["reach"] * 2
    lift = ca.vertcat(y[4], y[7]) - robot.ankle_height
    cost = w_speed * ca.sumsqr(ca.vertcat(*speed)) + w_lift * ca.sumsqr(lift)
    # cse: the three samples' kinematics share terms (the rows of one node, and so its
    # derivatives, evaluate each once).
    fun = ca.Function("limit_rows", [z, p, r], [ca.vertcat(*rows), cost], {"cse": True})
    return fun, labels


def clearance_block() -> tuple[ca.Function, list[str]]:
    """(z = y[k]; p = per point: line n_x, n_z, b, then local x, z; r) -> n · p − b per
    chosen outline point (POINTS_PER_PART of each leg part, both legs), cost 0."""
    y = ca.SX.sym("z", 9)
    p = ca.SX.sym("p", 5 * N_POINTS)
    r = ca.SX.sym("r", N_NUMBERS)
    robot = symbolic_robot(r)
    ls = link_states(robot, pose_of(robot, y))
    rows = []
    col = 0
    for leg in (0, 1):
        for part, m in zip(PARTS, POINTS_PER_PART, strict=True):
            link = ls[1 + 3 * leg + PARTS.index(part)]
            for _ in range(m):
                nx, nz, b, lx, lz = (p[5 * col + i] for i in range(5))
                px, pz = link.point(lx, lz)
                rows.append(nx * px + nz * pz - b)
                col += 1
    fun = ca.Function("clearance_rows", [y, p, r], [ca.vertcat(*rows), 0], {"cse": True})
    return fun, ["clearance"] * N_POINTS


def floor_block() -> tuple[ca.Function, list[str]]:
    """(z = y[k]; no p; r) -> heel and toe heights of the first leg's sole, then the
    second's (m), cost 0."""
    y = ca.SX.sym("z", 9)
    p = ca.SX.sym("p", 0)
    r = ca.SX.sym("r", N_NUMBERS)
    robot = symbolic_robot(r)
    ls = link_states(robot, pose_of(robot, y))
    rows = [
        ls[3 + 3 * leg].point(px, -robot.ankle_height)[1]
        for leg in (0, 1)
        for px in (-robot.foot.heel, robot.foot.toe)
    ]
    fun = ca.Function("floor_rows", [y, p, r], [ca.vertcat(*rows), 0], {"cse": True})
    return fun, ["floor"] * 4
