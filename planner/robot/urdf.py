"""A humanoid's URDF reduced to the planner's planar (sagittal) 7-link model.

Paper §III plans with "a seven link model ... in which all parts above the hip, including
head and arms, are integrated as one upper-body". This module builds that model from a
robot description (URDF) instead of a hand-written one. pinocchio (PyPI ``pin``) parses the
URDF, places every body in the reference posture and carries the mass properties; it is
imported lazily, so the base install works without it (``pip install 'stepover[robots]'``).

What the reduction does, in the reference posture (every joint at 0, except the joints the
caller sets in ``reference_posture``; the six leg pitch joints always at 0):

- Frame: the trunk link's frame (``trunk_link``, default the URDF's root link) is the world:
  x forward, z up, y to the robot's left, so the pitch axis is y. Every hip, knee and ankle
  pitch axis must be parallel to that y (±1 mrad), or the URDF is refused.
- Lengths: thigh = hip-axis height minus knee-axis height, shank = knee minus ankle, both
  from the joint origins; the leg must be straight there (knee and ankle axes below the hip
  axis within 1 mm), and both legs alike (1 mm).
- Segments: every body belongs to the last leg pitch joint on its path from the trunk: the
  thigh holds what lies between the hip pitch and the knee (a hip roll or yaw body placed
  after the hip pitch rides on the thigh), the shank what lies between knee and ankle pitch,
  the foot everything after the ankle pitch (ankle roll body, sole). Everything else (pelvis,
  torso, arms, head, hip yaw/roll bodies before the hip pitch) is the trunk.
- Mass properties: each segment's spatial inertias summed by pinocchio in the world frame.
  Left and right segments are merged: the model's thigh has half the pair's mass, the pair's
  CoM, and half the pair's pitch inertia about that CoM, so two model legs in the reference
  posture carry exactly the URDF's mass, CoM and sagittal inertia (I_yy about the CoM; the
  lateral y offsets of the legs do not enter I_yy).
- CoMs are given in the contract's link frames: trunk and thigh from the hip, shank from the
  knee, foot from the ankle, x forward and z up.
- Limits: the pitch joints' ``<limit lower upper velocity effort>``; the two legs' ranges are
  intersected and the caps take the smaller value. Angle convention: the contract reads a
  joint as a rotation about +y (the robot's left), as pinocchio and a URDF with ``axis 0 1 0``
  do (hip = φ_trunk - φ_thigh with φ counter-clockwise in the x-z drawing: a positive
  rotation about +y turns +z toward +x, i.e. clockwise in that drawing, so φ_child =
  φ_parent - q). A joint whose axis is -y reads the opposite angle: its range [lo, hi]
  becomes [-hi, -lo].
- Geometry: the collision shapes of each segment, placed in the reference posture and
  projected on the x-z plane by planner.robot.outline (boxes exactly, round shapes and
  meshes by containing polygons). The foot's sole is the lowest point of the foot's shapes:
  ankle height = depth of that point below the ankle axis; heel and toe (the contract's
  tips) = the foot outline's horizontal extent. The planner's support region runs from heel
  to toe, so a sole with rounded edges is credited with its full length (Talos: 8 mm at
  each end, inside the default ZMP margin).
- Meshes are loaded only when the URDF comes from a file (``mesh_dirs``: the CLI and the
  built-in robots); a URDF sent in a request never makes the service read files, so its
  meshes are ignored and a segment with mesh-only collision needs its outline (and, for the
  foot, ``foot``) from the caller.
- Walking height: ``hip_height_nominal`` defaults to the hip straight above the ankle with
  the knee bent by ``knee_bend`` (default 50°, HRP-2's half-sitting knee); ``knee_min``
  defaults to the paper's 15°.

The frontal plane (the model's ``frontal``: the contract's lateral fields), when the caller
names each leg's ``hip_yaw``, ``hip_roll`` and ``ankle_roll`` joints (all six, or none: a
sagittal-only model), in the same reference posture (those joints at 0 too):

- ``hip_width``: the lateral (y) distance between the two hip pitch joints' centres;
  ``step_width``: the caller's, else the distance between the two ankle pitch joints' centres
  with the legs straight. A lateral offset between a leg's hip and ankle centres is reduced
  to the tilt of that leg's plane (the contract's leg is the plane through hip, knee and
  ankle); the hips stay where the URDF has them. Roll and yaw axes that miss the hip (ankle)
  pitch centre are reduced to axes through it (notes say by how much).
- ``foot.inner``/``foot.outer``: the caller's (both), else the lateral extent, from the ankle
  pitch centre, of the foot's *sole shapes*: its collision shapes reaching down to the sole
  (their lowest point within SOLE_TOL of the foot's lowest point). Other foot shapes (Talos'
  ankle actuator housing, 0.114 m outward of the ankle but 0.07 m above the sole) bear no
  load and are left out. Inner is toward the walking line (-y for the left foot, +y for the
  right); the two feet's extents, mirrored, must agree (1 mm), else the smaller is kept.
  A request's URDF whose sole has only mesh shapes needs ``foot.inner``/``outer`` given.
- Each joint axis must be parallel (1 mrad, in the trunk frame) to x (hip and ankle roll)
  or z (hip yaw); the contract reads a roll about +x and a yaw about +z, so an axis -x or
  -z flips the URDF's range [lo, hi] to [-hi, -lo]. The range is the left leg's; the right
  leg's, so read and mirrored ([-hi, -lo]), must agree, else the two are intersected (notes
  say so). Speed and torque caps: the smaller of the two legs' ``<limit velocity effort>``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from planner.robot.frontal import ROLL_JOINTS, Frontal, RollJoint
from planner.robot.model import (
    Foot,
    JointCaps,
    JointLimits,
    Link,
    Links,
    Outlines,
    Polyline,
    RobotModel,
    RobotModelError,
    standing_angles,
)
from planner.robot.outline import hull, shape_points

AXIS_TOL = 1e-3  # rad: pitch axes parallel to the trunk's y (roll: x, yaw: z)
POINT_TOL = 1e-3  # m: leg straight, legs alike
SOLE_TOL = 5e-3  # m: a foot shape reaching this close to the foot's lowest point is the sole
KINDS = ("hip", "knee", "ankle")
SEGMENTS = ("thigh", "shank", "foot")  # the segment after each pitch joint
LATERAL_KINDS = ROLL_JOINTS  # hip_yaw, hip_roll, ankle_roll
LATERAL_AXES = {"hip_yaw": 2, "hip_roll": 0, "ankle_roll": 0}  # trunk-frame axis: z, x, x


@dataclass(frozen=True)
class LegJoints:
    """The URDF names of one leg's pitch joints, and (optionally, all three or none) its
    yaw and roll joints: these give the model its lateral fields (``frontal``)."""

    hip: str
    knee: str
    ankle: str
    hip_yaw: str | None = None
    hip_roll: str | None = None
    ankle_roll: str | None = None


@dataclass(frozen=True)
class UrdfSpec:
    """What the URDF does not say: which joints are the legs' pitch joints, and options."""

    left: LegJoints
    right: LegJoints
    trunk_link: str | None = None  # default: the URDF's root link
    name: str | None = None  # default: the URDF's robot name
    reference_posture: Mapping[str, float] = field(default_factory=dict)  # rad (or m)
    knee_bend: float = math.radians(50.0)  # rad, knee of the nominal walking posture
    hip_height_nominal: float | None = None  # m; default from knee_bend
    knee_min: float = math.radians(15.0)  # rad, q_min of §IV.A
    foot: Foot | None = None  # overrides the sole's heel/toe from collision geometry
    ankle_height: float | None = None  # m, with a caller-given foot outline
    outlines: Mapping[str, Polyline] = field(default_factory=dict)  # thigh/shank/foot
    # the lateral fields (with the legs' yaw and roll joints named): None = from the URDF
    step_width: float | None = None  # m, between the ankles walking; default: hip-to-ankle
    foot_inner: float | None = None  # m, ankle to the sole's inner edge (with foot_outer)
    foot_outer: float | None = None  # m, ankle to the sole's outer edge (with foot_inner)

    @property
    def lateral(self) -> bool:
        """Whether the legs' yaw and roll joints are named (the model gets ``frontal``)."""
        return any(getattr(getattr(self, s), k) for s in ("left", "right") for k in LATERAL_KINDS)


def _pin() -> Any:
    try:
        import pinocchio
    except ImportError:  # pragma: no cover - depends on the install
        raise RobotModelError(
            ("urdf",),
            "reducing a URDF needs pinocchio: pip install 'stepover[robots]' (or pin)",
        ) from None
    return pinocchio


# XML pre-checks: clear messages before pinocchio's C++ parser sees the text ------------
def _parse_xml(xml: str, read_meshes: bool) -> tuple[ET.Element, str, set[str]]:
    """The root element, the text handed to pinocchio, and the links whose mesh collision
    shapes were dropped (a request's URDF never makes the service read files)."""
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise RobotModelError(("urdf",), f"is not XML: {exc}") from None
    if root.tag != "robot":
        raise RobotModelError(("urdf",), f"the root element is <{root.tag}>, not <robot>")
    dropped: set[str] = set()
    for link in root.findall("link"):
        for vis in link.findall("visual"):
            link.remove(vis)  # never needed, and may name files
        if read_meshes:
            continue
        for col in link.findall("collision"):
            if col.find("geometry/mesh") is not None:
                link.remove(col)
                dropped.add(link.get("name", "?"))
    return root, ET.tostring(root, encoding="unicode"), dropped


def _check_names(root: ET.Element, spec: UrdfSpec) -> None:
    joints = {j.get("name"): j for j in root.findall("joint") if j.get("name")}
    links = {ln.get("name") for ln in root.findall("link")}
    for side in ("left", "right"):
        leg: LegJoints = getattr(spec, side)
        for kind in KINDS:
            _revolute(joints, side, kind, getattr(leg, kind), "pitch")
    names = [getattr(getattr(spec, s), k) for s in ("left", "right") for k in KINDS]
    if len(set(names)) != 6:
        raise RobotModelError(("legs",), "the six leg pitch joints must be distinct joints")
    _check_lateral_names(joints, spec)
    if spec.trunk_link is not None and spec.trunk_link not in links:
        raise RobotModelError(("trunk_link",), f"link {spec.trunk_link!r} not found in the URDF")


def _revolute(
    joints: Mapping[str | None, ET.Element], side: str, kind: str, name: str, what: str
) -> None:
    """The leg joint ``name`` exists in the URDF and turns (``what``: which joint it is)."""
    j = joints.get(name)
    if j is None:
        known = ", ".join(sorted(str(n) for n in joints)[:40])
        raise RobotModelError(
            ("legs", side, kind), f"joint {name!r} not found in the URDF (joints: {known})"
        )
    if j.get("type") not in ("revolute", "continuous"):
        raise RobotModelError(
            ("legs", side, kind),
            f"joint {name!r} is {j.get('type')!r}, not a revolute {what} joint",
        )


def _check_lateral_names(joints: Mapping[str | None, ET.Element], spec: UrdfSpec) -> None:
    """The yaw and roll joints: all six named or none, each a revolute joint of the URDF;
    the lateral options only with them. (Distinct joints: :func:`_frontal`, after the pitch
    axes are checked.)"""
    given = {(s, k): getattr(getattr(spec, s), k) for s in ("left", "right") for k in LATERAL_KINDS}
    options: dict[tuple[str, ...], float | None] = {
        ("step_width",): spec.step_width,
        ("foot", "inner"): spec.foot_inner,
        ("foot", "outer"): spec.foot_outer,
    }
    if not spec.lateral:
        for loc, v in options.items():
            if v is not None:
                raise RobotModelError(
                    loc,
                    "is a lateral field: it needs each leg's hip_yaw, hip_roll and ankle_roll "
                    "joints named (legs.left, legs.right)",
                )
        return
    missing = [f"{s}.{k}" for (s, k), n in given.items() if not n]
    if missing:
        side, kind = missing[0].split(".")
        raise RobotModelError(
            ("legs", side, kind),
            "the lateral fields need each leg's hip_yaw, hip_roll and ankle_roll joints, all "
            f"six or none; missing: {', '.join(missing)}",
        )
    for (side, kind), name in given.items():
        _revolute(joints, side, kind, name, kind.replace("_", " "))
    if (spec.foot_inner is None) != (spec.foot_outer is None):
        which = "outer" if spec.foot_outer is None else "inner"
        raise RobotModelError(("foot", which), "foot.inner and foot.outer go together")


def _axis(root: ET.Element, name: str) -> np.ndarray:
    j = next(j for j in root.findall("joint") if j.get("name") == name)
    el = j.find("axis")
    axis = (
        np.array([1.0, 0.0, 0.0]) if el is None else np.fromstring(el.get("xyz", "1 0 0"), sep=" ")
    )
    n = float(np.linalg.norm(axis)) if axis.shape == (3,) else 0.0
    if not n > 0.0:
        raise RobotModelError(("urdf",), f"joint {name!r} has no valid <axis xyz>")
    return axis / n


# The reduction ---------------------------------------------------------------------------
def reduce_urdf(xml: str, spec: UrdfSpec, mesh_dirs: Sequence[str] | None = None) -> RobotModel:
    """The planar 7-link model of a URDF (raises ``RobotModelError`` naming what is wrong).

    ``mesh_dirs``: directories that ``package://`` and relative mesh paths resolve against;
    None (a URDF from a request) reads no file and ignores mesh collision shapes."""
    pin = _pin()
    root, text, dropped = _parse_xml(xml, mesh_dirs is not None)
    _check_names(root, spec)
    try:
        model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
    except Exception as exc:  # pinocchio raises plain ValueError/RuntimeError
        raise RobotModelError(
            ("urdf",),
            f"pinocchio cannot read it ({exc}): a joint naming a missing link, a cycle, a "
            "repeated name, a revolute joint without <limit>, or a malformed number",
        ) from None
    data = model.createData()

    ids: dict[tuple[str, str], int] = {}
    lateral_ids: dict[tuple[str, str], int] = {}
    for side in ("left", "right"):
        leg = getattr(spec, side)
        for kind in KINDS:
            ids[side, kind] = model.getJointId(getattr(leg, kind))
        if spec.lateral:
            for kind in LATERAL_KINDS:
                lateral_ids[side, kind] = model.getJointId(getattr(leg, kind))
    q = _reference_configuration(pin, model, spec, ids, lateral_ids)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    world = _trunk_frame(pin, model, data, spec)  # trunk frame in pinocchio's world
    w_inv = world.inverse()

    # Pitch axes, sign convention and the sagittal joint points.
    y = np.array([0.0, 1.0, 0.0])
    signs: dict[tuple[str, str], float] = {}
    pts: dict[tuple[str, str], np.ndarray] = {}
    for key, jid in ids.items():
        m_j = w_inv * data.oMi[jid]
        a = m_j.rotation @ _axis(root, model.names[jid])
        if np.linalg.norm(np.cross(a, y)) > AXIS_TOL:
            raise RobotModelError(
                ("legs", key[0], key[1]),
                f"pitch axes are not parallel: joint {model.names[jid]!r} turns about "
                f"{np.round(a, 4).tolist()} in the trunk frame, the other pitch joints and "
                "the contract about the trunk's y axis [0, 1, 0]",
            )
        signs[key] = 1.0 if a @ y > 0 else -1.0
        pts[key] = m_j.translation[[0, 2]]

    segment_of = _segments(model, ids, spec)
    lengths = _lengths(pts)
    lu, ll = lengths
    hip = 0.5 * (pts["left", "hip"] + pts["right", "hip"])
    origin = {"trunk": hip, "thigh": hip, "shank": hip - [0, lu], "foot": hip - [0, lu + ll]}

    links = _lump(pin, model, data, w_inv, segment_of, origin)
    outlines, foot, ankle_h, soles = _geometry(
        pin, model, data, w_inv, text, mesh_dirs, segment_of, pts, spec, dropped
    )
    frontal, frontal_notes = (
        _frontal(pin, model, data, w_inv, root, spec, ids, lateral_ids, soles, dropped, segment_of)
        if spec.lateral
        else (None, {})
    )
    limits, speed, torque, lim_notes = _limits(model, ids, signs)
    name = spec.name or (root.get("name") or "urdf")[:64]
    hip_h, nominal_note = _nominal(spec, lu, ll, ankle_h)
    notes = {
        "source": f"reduced from the URDF of robot {root.get('name')!r} by planner.robot.urdf "
        "(pinocchio), reference posture: leg pitch joints 0"
        + (f", {dict(spec.reference_posture)}" if spec.reference_posture else ""),
        "thigh_length, shank_length": "hip-knee and knee-ankle pitch-axis distances in the "
        "reference posture (legs straight)",
        "ankle_height, foot": "lowest point of the foot's collision shapes below the ankle "
        "axis; heel/toe: the foot outline's horizontal extent"
        if spec.foot is None
        else "given by the caller",
        "links": "URDF inertias lumped per segment by pinocchio (trunk: everything above the "
        "hip pitch joints), left and right merged",
        "outlines": "collision shapes projected on the sagittal plane (boxes exact, round "
        "shapes by circumscribed 16-gons, meshes by convex hull; hulls over 24 vertices "
        "simplified to 24, still containing them)",
        "hip_height_nominal": nominal_note,
        "knee_min": f"{math.degrees(spec.knee_min):g} deg (the paper's q_min unless given)",
        **lim_notes,
        **frontal_notes,
    }
    model = RobotModel(
        name=name,
        thigh_length=lu,
        shank_length=ll,
        ankle_height=ankle_h,
        foot=foot,
        hip_height_nominal=hip_h,
        knee_min=spec.knee_min,
        links=links,
        outlines=outlines,
        joint_limits=limits,
        speed_limits=speed,
        torque_limits=torque,
        frontal=frontal,
        notes=notes,
    )
    _check_nominal(model)
    return model


def _check_nominal(model: RobotModel) -> None:
    """The walking posture (hip over the ankle at hip_height_nominal, flat feet) must lie
    within the pitch joints' ranges: the planner starts and ends every plan in it."""
    thigh, shank = standing_angles(model, model.hip_height_nominal)
    joints = {"hip": -thigh, "knee": thigh - shank, "ankle": shank}
    for kind, q in joints.items():
        lo, hi = getattr(model.joint_limits, kind)
        if not lo <= q <= hi:
            raise RobotModelError(
                ("hip_height_nominal",),
                f"the legs cannot reach the walking posture at {model.hip_height_nominal:.4f} m: "
                f"its {kind} angle {q:.4f} rad lies outside the range [{lo:.4g}, {hi:.4g}]",
            )


def _reference_configuration(
    pin: Any,
    model: Any,
    spec: UrdfSpec,
    ids: Mapping[tuple[str, str], int],
    lateral_ids: Mapping[tuple[str, str], int],
) -> np.ndarray:
    q = pin.neutral(model)
    q[:7] = [0, 0, 0, 0, 0, 0, 1]
    leg_ids = set(ids.values())
    for name, value in spec.reference_posture.items():
        loc = ("reference_posture", name)
        if not model.existJointName(name):
            raise RobotModelError(loc, f"no movable joint {name!r} in the URDF")
        jid = model.getJointId(name)
        if jid in leg_ids:
            raise RobotModelError(loc, "the leg pitch joints are straight (0) by definition")
        if jid in lateral_ids.values():
            raise RobotModelError(
                loc, "the legs' yaw and roll joints are at 0 (legs straight) by definition"
            )
        j = model.joints[jid]
        if j.nq == 2 and j.nv == 1:  # continuous joint: (cos, sin)
            q[j.idx_q : j.idx_q + 2] = [math.cos(value), math.sin(value)]
            continue
        if j.nq != 1:
            raise RobotModelError(loc, f"joint {name!r} is not a one-degree-of-freedom joint")
        lo, hi = model.lowerPositionLimit[j.idx_q], model.upperPositionLimit[j.idx_q]
        if not lo - 1e-9 <= value <= hi + 1e-9:
            raise RobotModelError(
                loc, f"the robot cannot reach its reference posture: {value} outside [{lo}, {hi}]"
            )
        q[j.idx_q] = value
    for (side, kind), jid in ids.items():
        j = model.joints[jid]
        if j.nq == 1:
            lo, hi = model.lowerPositionLimit[j.idx_q], model.upperPositionLimit[j.idx_q]
            if not lo - 1e-9 <= 0.0 <= hi + 1e-9:
                raise RobotModelError(
                    ("legs", side, kind),
                    f"the leg cannot reach its reference posture (straight, 0 rad): joint "
                    f"{model.names[jid]!r} ranges over [{lo:.4g}, {hi:.4g}] rad",
                )
    return q


def _trunk_frame(pin: Any, model: Any, data: Any, spec: UrdfSpec) -> Any:
    if spec.trunk_link is None:
        return data.oMi[1]  # the free flyer carries the URDF's root link
    fid = model.getFrameId(spec.trunk_link, pin.BODY)
    if fid >= model.nframes:
        raise RobotModelError(("trunk_link",), f"link {spec.trunk_link!r} not found in the URDF")
    return data.oMf[fid]


def _lengths(pts: Mapping[tuple[str, str], np.ndarray]) -> tuple[float, float]:
    out: dict[str, list[float]] = {"thigh": [], "shank": []}
    for side in ("left", "right"):
        h, k, a = pts[side, "hip"], pts[side, "knee"], pts[side, "ankle"]
        for upper, lower, what in ((h, k, "knee"), (h, a, "ankle")):
            if abs(lower[0] - upper[0]) > POINT_TOL or lower[1] >= upper[1]:
                raise RobotModelError(
                    ("legs", side, what),
                    f"the leg is not straight in the reference posture: the {what} axis is "
                    f"{lower[0] - upper[0]:+.4f} m ahead of and {upper[1] - lower[1]:.4f} m "
                    "below the hip axis (it must be straight below it)",
                )
        out["thigh"].append(float(h[1] - k[1]))
        out["shank"].append(float(k[1] - a[1]))
    if np.linalg.norm(pts["left", "hip"] - pts["right", "hip"]) > POINT_TOL:
        raise RobotModelError(("legs",), "the hip pitch axes of the two legs do not coincide")
    for name, (lv, rv) in out.items():
        if abs(lv - rv) > POINT_TOL:
            raise RobotModelError(
                ("legs",), f"the legs differ: {name} {lv:.4f} m (left) vs {rv:.4f} m (right)"
            )
    return 0.5 * sum(out["thigh"]), 0.5 * sum(out["shank"])


def _segments(
    model: Any, ids: Mapping[tuple[str, str], int], spec: UrdfSpec
) -> dict[int, tuple[str, str | None]]:
    """joint id -> (segment, side): the last leg pitch joint on the path from the root."""
    by_id = {jid: (SEGMENTS[KINDS.index(kind)], side) for (side, kind), jid in ids.items()}
    out: dict[int, tuple[str, str | None]] = {}
    for i in range(1, model.njoints):
        j = i
        while j > 0 and j not in by_id:
            j = model.parents[j]
        out[i] = by_id[j] if j > 0 else ("trunk", None)
    # The leg chains: the knee below the hip, the ankle below the knee.
    for side in ("left", "right"):
        chain = [ids[side, k] for k in KINDS]
        for upper, lower, kind in ((chain[0], chain[1], "knee"), (chain[1], chain[2], "ankle")):
            j = model.parents[lower]
            while j > 0 and j != upper:
                j = model.parents[j]
            if j != upper:
                raise RobotModelError(
                    ("legs", side, kind),
                    f"joint {model.names[lower]!r} does not follow {model.names[upper]!r} in "
                    "the URDF's tree (a leg is hip pitch -> knee -> ankle pitch)",
                )
    if spec.trunk_link is not None:
        # The trunk frame must ride on the trunk, not on a leg.
        import pinocchio as pin

        parent = model.frames[model.getFrameId(spec.trunk_link, pin.BODY)].parentJoint
        if parent > 0 and out[parent][0] != "trunk":
            raise RobotModelError(
                ("trunk_link",), "the trunk link lies below a leg's hip pitch joint"
            )
    return out


def _lump(
    pin: Any,
    model: Any,
    data: Any,
    w_inv: Any,
    segment_of: Mapping[int, tuple[str, str | None]],
    origin: Mapping[str, np.ndarray],
) -> Links:
    total = {s: pin.Inertia.Zero() for s in ("trunk", "thigh", "shank", "foot")}
    per_leg: dict[tuple[str, str | None], float] = {}
    members: dict[str, list[str]] = {s: [] for s in total}
    for i in range(1, model.njoints):
        seg, side = segment_of[i]
        inertia = (w_inv * data.oMi[i]).act(model.inertias[i])
        total[seg] = total[seg] + inertia
        per_leg[seg, side] = per_leg.get((seg, side), 0.0) + float(model.inertias[i].mass)
        members[seg].append(model.names[i])
    out = {}
    for seg, inertia in total.items():
        sides = (None,) if seg == "trunk" else ("left", "right")
        for side in sides:
            if not per_leg.get((seg, side), 0.0) > 0.0:
                where = seg if side is None else f"{side} {seg}"
                raise RobotModelError(
                    ("links", seg, "mass"),
                    f"the {where} has no inertia in the URDF (no <inertial> with a positive mass "
                    f"on the bodies of joints {members[seg]})",
                )
        share = 1.0 if seg == "trunk" else 0.5  # the pair of legs -> one model leg
        com = np.asarray(inertia.lever)[[0, 2]] - origin[seg]
        out[seg] = Link(
            mass=float(inertia.mass) * share,
            com=(float(com[0]), float(com[1])),
            inertia=float(np.asarray(inertia.inertia)[1, 1]) * share,
        )
    return Links(**out)


# Collision geometry -> sagittal outlines ---------------------------------------------
def _geometry(
    pin: Any,
    model: Any,
    data: Any,
    w_inv: Any,
    text: str,
    mesh_dirs: Sequence[str] | None,
    segment_of: Mapping[int, tuple[str, str | None]],
    pts: Mapping[tuple[str, str], np.ndarray],
    spec: UrdfSpec,
    dropped: set[str],
) -> tuple[Outlines, Foot, float, dict[str, list[np.ndarray]]]:
    """The outlines, foot and ankle height; and per side the foot's collision shapes'
    points in the trunk frame (for the sole's lateral extent, :func:`_sole_extent`)."""
    try:
        geom = pin.buildGeomFromUrdfString(
            model, text, pin.COLLISION, package_dirs=list(mesh_dirs or [])
        )
    except Exception as exc:
        raise RobotModelError(("urdf",), f"its collision geometry cannot be read: {exc}") from None
    proximal = dict(zip(SEGMENTS, KINDS, strict=True))
    clouds: dict[str, list[np.ndarray]] = {s: [] for s in SEGMENTS}
    soles: dict[str, list[np.ndarray]] = {"left": [], "right": []}
    for go in geom.geometryObjects:
        seg, side = segment_of[go.parentJoint]
        if side is None:
            continue
        local = shape_points(go.geometry)
        if local is None:
            continue
        m = w_inv * data.oMi[go.parentJoint] * go.placement
        world = local @ np.asarray(m.rotation).T + np.asarray(m.translation)
        clouds[seg].append(world[:, [0, 2]] - pts[side, proximal[seg]])
        if seg == "foot" and len(world):
            soles[side].append(world)
    outlines: dict[str, Polyline] = {}
    for seg in SEGMENTS:
        given = spec.outlines.get(seg)
        if given is not None:
            outlines[seg] = tuple(given)
        elif clouds[seg]:
            cloud = np.vstack(clouds[seg])
            if not (np.isfinite(cloud).all() and np.abs(cloud).max() <= 2.0):
                raise RobotModelError(
                    ("outlines", seg), f"the {seg}'s collision shapes reach beyond 2 m"
                )
            try:
                outlines[seg] = hull(cloud)
            except Exception:  # scipy's QhullError: the shapes project to a point or line
                raise RobotModelError(
                    ("outlines", seg), f"the {seg}'s collision shapes have no area in x-z: give it"
                ) from None
        else:
            mine = sorted(n for n in dropped if _link_segment(pin, model, n, segment_of) == seg)
            why = (
                f" (links {mine} have mesh collision shapes, which are read only "
                "from a URDF file, never from a request)"
                if mine
                else ""
            )
            raise RobotModelError(
                ("outlines", seg), f"the {seg} has no collision shape to outline{why}: give it"
            )
    foot_pts = np.asarray(outlines["foot"])
    # heel and toe are the foot's tips (contract): the planner keeps the foot's whole outline
    # within them when it places a foot next to the boundary.
    foot = spec.foot or Foot(heel=float(-foot_pts[:, 0].min()), toe=float(foot_pts[:, 0].max()))
    ankle_h = spec.ankle_height if spec.ankle_height is not None else float(-foot_pts[:, 1].min())
    return Outlines(**outlines), foot, ankle_h, soles


def _link_segment(
    pin: Any, model: Any, link: str, segment_of: Mapping[int, tuple[str, str | None]]
) -> str | None:
    fid = model.getFrameId(link, pin.BODY)
    if fid >= model.nframes:
        return None
    parent = model.frames[fid].parentJoint
    return segment_of[parent][0] if parent > 0 else "trunk"


# The frontal plane ---------------------------------------------------------------------
def _frontal(
    pin: Any,
    model: Any,
    data: Any,
    w_inv: Any,
    root: ET.Element,
    spec: UrdfSpec,
    ids: Mapping[tuple[str, str], int],
    lateral_ids: Mapping[tuple[str, str], int],
    soles: Mapping[str, list[np.ndarray]],
    dropped: set[str],
    segment_of: Mapping[int, tuple[str, str | None]],
) -> tuple[Frontal, dict[str, str]]:
    """The lateral fields (module docstring, "The frontal plane") and their notes."""
    if len({*ids.values(), *lateral_ids.values()}) != 12:
        raise RobotModelError(
            ("legs",), "the legs' pitch, yaw and roll joints must be twelve distinct joints"
        )
    place = {key: w_inv * data.oMi[jid] for key, jid in {**ids, **lateral_ids}.items()}
    centre = {key: np.asarray(m.translation) for key, m in place.items()}
    notes: dict[str, str] = {}

    # The joints: on their leg, axes along x (roll) or z (yaw), and where the axes pass.
    signs: dict[tuple[str, str], float] = {}
    misses: list[str] = []
    for (side, kind), jid in lateral_ids.items():
        name = model.names[jid]
        _on_leg(model, ids, side, kind, jid)
        a = place[side, kind].rotation @ _axis(root, name)
        unit = np.eye(3)[LATERAL_AXES[kind]]
        if np.linalg.norm(np.cross(a, unit)) > AXIS_TOL:
            raise RobotModelError(
                ("legs", side, kind),
                f"joint {name!r} turns about {np.round(a, 4).tolist()} in the trunk frame: a "
                f"{kind.replace('_', ' ')} joint turns about the trunk's "
                f"{'xyz'[LATERAL_AXES[kind]]} axis {unit.astype(int).tolist()} (within 1 mrad)",
            )
        signs[side, kind] = 1.0 if a @ unit > 0 else -1.0
        r = centre[side, "ankle" if kind == "ankle_roll" else "hip"] - centre[side, kind]
        miss = float(np.linalg.norm(r - (r @ a) * a))
        if miss > POINT_TOL:
            misses.append(f"{name} {miss:.4f} m")

    # Widths, and the legs' lateral offsets reduced to the leg plane's tilt.
    y = {key: float(c[1]) for key, c in centre.items()}
    hip_width = abs(y["left", "hip"] - y["right", "hip"])
    ankles = abs(y["left", "ankle"] - y["right", "ankle"])
    step_width = spec.step_width if spec.step_width is not None else ankles
    offsets = []
    for side in ("left", "right"):
        dy = y[side, "ankle"] - y[side, "hip"]
        dk = y[side, "knee"] - y[side, "hip"]
        drop = float(centre[side, "hip"][2] - centre[side, "ankle"][2])
        if abs(dy) > POINT_TOL or abs(dk) > POINT_TOL:
            offsets.append(
                f"{side}: ankle {dy:+.4f} m, knee {dk:+.4f} m (y) from the hip, a leg plane "
                f"tilted {math.degrees(math.atan2(abs(dy), drop)):.2f} deg standing straight"
            )
    notes["hip_width"] = (
        f"{hip_width:.4f} m: the hip pitch joints' centres (y {y['left', 'hip']:+.4f} / "
        f"{y['right', 'hip']:+.4f} m in the trunk frame)"
    )
    notes["step_width"] = (
        "given by the caller"
        if spec.step_width is not None
        else f"{ankles:.4f} m: the ankle pitch joints' centres with the legs straight (y "
        f"{y['left', 'ankle']:+.4f} / {y['right', 'ankle']:+.4f} m)"
    )
    notes["frontal reduction"] = (
        "each leg is the plane through its hip, knee and ankle joint centres (contract, The "
        "frontal plane); "
        + (
            "lateral offsets reduced to the leg plane's tilt, the hips kept where the URDF "
            "has them: " + "; ".join(offsets)
            if offsets
            else "the knee and ankle centres lie straight below the hip's (y within 1 mm)"
        )
        + (
            "; yaw and roll axes missing the hip (ankle) pitch centre, reduced to axes "
            "through it: " + ", ".join(misses)
            if misses
            else "; the yaw and roll axes pass through the hip (ankle) pitch centres (1 mm)"
        )
    )

    # The sole's lateral extent.
    if spec.foot_inner is not None and spec.foot_outer is not None:
        inner, outer = spec.foot_inner, spec.foot_outer
        notes["foot.inner, foot.outer"] = "given by the caller"
    else:
        mine = sorted(n for n in dropped if _link_segment(pin, model, n, segment_of) == "foot")
        inner, outer, note = _sole_extent(soles, {s: centre[s, "ankle"] for s in soles}, mine)
        notes["foot.inner, foot.outer"] = note

    # Ranges (the left leg's, the right's mirrored), speed and torque caps.
    joints: dict[str, RollJoint] = {}
    flipped, disagree = [], []
    for kind in LATERAL_KINDS:
        rng: dict[str, tuple[float, float]] = {}
        v, e = math.inf, math.inf
        for side in ("left", "right"):
            jid = lateral_ids[side, kind]
            a, b, vj, ej = _joint_limit(model, jid, signs[side, kind])
            if signs[side, kind] < 0:
                flipped.append(model.names[jid])
            rng[side] = (max(a, -math.pi), min(b, math.pi))
            v, e = min(v, vj), min(e, ej)
        (lo, hi), (rlo, rhi) = rng["left"], rng["right"]
        if abs(lo + rhi) > 1e-9 or abs(hi + rlo) > 1e-9:
            disagree.append(
                f"{kind}: left [{lo:.6g}, {hi:.6g}], right mirrored [{-rhi:.6g}, {-rlo:.6g}]"
            )
            lo, hi = max(lo, -rhi), min(hi, -rlo)
            if not lo < hi:
                raise RobotModelError(
                    ("legs", "left", kind),
                    "the two legs' ranges (the right's mirrored) do not overlap",
                )
        joints[kind] = RollJoint(
            lo, hi, v if 0.0 < v < 1e300 else None, e if 0.0 < e < 1e300 else None
        )
    names = {k: model.names[lateral_ids["left", k]] for k in joints}
    notes["joint_limits.hip_yaw, hip_roll, ankle_roll"] = (
        "URDF <limit lower upper> of the left leg's "
        + ", ".join(f"{names[k]} ({k})" for k in joints)
        + ", read as a yaw about +z and rolls about +x, clipped to ±pi (the right leg "
        "mirrored: [-high, -low])"
        + (f"; axis -x/-z, signs flipped: {flipped}" if flipped else "")
        + (
            "; the legs disagree, the left's range intersected with the right's mirrored: "
            + "; ".join(disagree)
            if disagree
            else "; the right leg's, mirrored, agree"
        )
    )
    for group, attr, what in (
        ("speed_limits", "speed", "velocity"),
        ("torque_limits", "torque", "effort"),
    ):
        none = [k for k, j in joints.items() if getattr(j, attr) is None]
        notes[f"{group}.hip_yaw, hip_roll, ankle_roll"] = (
            f"URDF <limit {what}>, the smaller of the two legs"
            + (f"; none for {none} (0 or absent in the URDF)" if none else "")
        )
    return (
        Frontal(hip_width=hip_width, step_width=step_width, inner=inner, outer=outer, **joints),
        notes,
    )


def _on_leg(model: Any, ids: Mapping[tuple[str, str], int], side: str, kind: str, jid: int) -> None:
    """The hip yaw and roll lie above the knee, the ankle roll below it, on ``side``'s leg."""

    def ancestors(i: int) -> set[int]:
        out = set()
        while i > 0:
            i = model.parents[i]
            out.add(i)
        return out

    knee = ids[side, "knee"]
    ok = jid in ancestors(knee) if kind.startswith("hip") else knee in ancestors(jid)
    if not ok:
        where = "above the knee" if kind.startswith("hip") else "below the knee"
        raise RobotModelError(
            ("legs", side, kind),
            f"joint {model.names[jid]!r} does not lie on the {side} leg {where} "
            f"({model.names[knee]!r}) in the URDF's tree",
        )


def _sole_extent(
    soles: Mapping[str, list[np.ndarray]], ankle: Mapping[str, np.ndarray], mine: list[str]
) -> tuple[float, float, str]:
    """foot.inner and foot.outer from the sole shapes (module docstring), with the note."""
    per_side: dict[str, tuple[float, float]] = {}
    whole: dict[str, tuple[float, float]] = {}
    for side, shapes in soles.items():
        if not shapes:
            why = (
                f": links {mine} have mesh collision shapes, which are read only from a URDF "
                "file, never from a request"
                if mine
                else ""
            )
            raise RobotModelError(
                ("foot", "inner"),
                f"the {side} foot has no collision shape giving the sole's lateral extent{why}: "
                "give foot.inner and foot.outer",
            )
        bottom = min(float(w[:, 2].min()) for w in shapes)
        sole = np.vstack([w for w in shapes if w[:, 2].min() <= bottom + SOLE_TOL])
        every = np.vstack(shapes)
        for out, pts in ((per_side, sole), (whole, every)):
            lo, hi = (
                float(pts[:, 1].min() - ankle[side][1]),
                float(pts[:, 1].max() - ankle[side][1]),
            )
            # inner is toward the walking line: -y of the left ankle, +y of the right
            out[side] = (-lo, hi) if side == "left" else (hi, -lo)
    (li, lo_), (ri, ro) = per_side["left"], per_side["right"]
    inner, outer = min(li, ri), min(lo_, ro)
    if not (inner > 0.0 and outer > 0.0):
        raise RobotModelError(
            ("foot", "inner" if not inner > 0.0 else "outer"),
            f"the sole's collision shapes do not reach past the ankle on both sides (inner "
            f"{inner:.4f}, outer {outer:.4f} m): give foot.inner and foot.outer",
        )
    note = (
        f"{inner:.4f} / {outer:.4f} m: lateral extent, from the ankle pitch centre, of the "
        f"foot's collision shapes reaching the sole (lowest point within {SOLE_TOL * 1e3:g} mm "
        "of the foot's)"
    )
    if abs(li - ri) > POINT_TOL or abs(lo_ - ro) > POINT_TOL:
        note += (
            f"; the feet differ (left {li:.4f} / {lo_:.4f}, right {ri:.4f} / {ro:.4f} m): "
            "the smaller kept"
        )
    wi, wo = (min(whole["left"][i], whole["right"][i]) for i in (0, 1))
    if wi > inner + POINT_TOL or wo > outer + POINT_TOL:
        note += (
            f"; the foot's other shapes, above the sole, reach {wi:.4f} / {wo:.4f} m (left out: "
            "they bear no load)"
        )
    if mine:
        note += f"; mesh shapes of {mine} not read (a request's URDF)"
    return inner, outer, note


# Limits and the walking posture ---------------------------------------------------------
def _joint_limit(model: Any, jid: int, sign: float) -> tuple[float, float, float, float]:
    """A joint's <limit>: lower, upper (read in the contract's sense: flipped for an axis
    pointing the other way, ``sign`` < 0), velocity and effort."""
    j = model.joints[jid]
    a, b = (
        (float(model.lowerPositionLimit[j.idx_q]), float(model.upperPositionLimit[j.idx_q]))
        if j.nq == 1
        else (-math.inf, math.inf)
    )
    if sign < 0:
        a, b = -b, -a
    return a, b, float(model.velocityLimit[j.idx_v]), float(model.effortLimit[j.idx_v])


def _limits(
    model: Any, ids: Mapping[tuple[str, str], int], signs: Mapping[tuple[str, str], float]
) -> tuple[JointLimits, JointCaps | None, JointCaps | None, dict[str, str]]:
    ranges: dict[str, tuple[float, float]] = {}
    speed: dict[str, float] = {}
    effort: dict[str, float] = {}
    for kind in KINDS:
        lo, hi, v, e = -math.pi, math.pi, math.inf, math.inf
        for side in ("left", "right"):
            a, b, vj, ej = _joint_limit(model, ids[side, kind], signs[side, kind])
            lo, hi = max(lo, a), min(hi, b)
            v, e = min(v, vj), min(e, ej)
        if not lo < hi:
            raise RobotModelError(("legs", "left", kind), "the two legs' ranges do not overlap")
        ranges[kind] = (lo, hi)
        speed[kind], effort[kind] = v, e

    def caps(d: dict[str, float]) -> JointCaps | None:
        ok = all(0.0 < x < 1e300 for x in d.values())
        return JointCaps(**d) if ok else None

    flipped = [model.names[i] for k, i in ids.items() if signs[k] < 0]
    notes = {
        "joint_limits": "URDF <limit lower upper> of the pitch joints, both legs' ranges "
        "intersected, clipped to ±pi" + (f"; axis -y, signs flipped: {flipped}" if flipped else ""),
        "speed_limits": "URDF <limit velocity>, the smaller of the two legs"
        if caps(speed)
        else "none: the URDF gives no velocity limit for every pitch joint",
        "torque_limits": "URDF <limit effort>, the smaller of the two legs"
        if caps(effort)
        else "none: the URDF gives no effort limit for every pitch joint",
    }
    return JointLimits(**ranges), caps(speed), caps(effort), notes


def _nominal(spec: UrdfSpec, lu: float, ll: float, ankle_h: float) -> tuple[float, str]:
    if spec.hip_height_nominal is not None:
        return spec.hip_height_nominal, "given by the caller"
    d = math.sqrt(lu * lu + ll * ll + 2 * lu * ll * math.cos(spec.knee_bend))
    return ankle_h + d, (
        f"hip straight above the ankle with the knee bent {math.degrees(spec.knee_bend):.2f} "
        f"deg: {ankle_h:.4f} + {d:.4f} m"
    )
