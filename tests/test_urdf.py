"""planner.robot.urdf: a URDF reduced to the planar 7-link model, checked against pinocchio on the
whole robot (CoM, centroidal pitch inertia), in the reference posture and bent, with the sign
conventions made explicit; and every refusal a URDF can earn.

The test biped (planner/data/biped.urdf) has hip yaw/roll before the hip pitch, an ankle roll
after the ankle pitch, arms, rotated inertias, and a right knee turning about -y. Talos comes
from example-robot-data (the test extra). The lateral fields (``frontal``: hip and step width,
the sole's inner and outer extent, the yaw and roll joints) are checked against the URDFs'
numbers read here with xml.etree (and Talos' sole mesh read as STL), not through pinocchio.

Without pinocchio (the ``robots`` extra, in the ``dev`` extra) the tests that reduce a URDF
skip; Talos' also skip without example-robot-data."""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import replace
from importlib import resources
from typing import Any

import numpy as np
import pytest

from planner.robot.builtin import get_builtin, robots_extra_missing
from planner.robot.kinematics import LegJoints as JointAngles
from planner.robot.kinematics import Pose, angles_from_joints, center_of_mass, link_states
from planner.robot.model import Foot, RobotModelError, robot_from_dict, robot_to_dict
from planner.robot.outline import hull
from planner.robot.urdf import LegJoints, UrdfSpec, reduce_urdf

try:
    import pinocchio as pin
except ImportError:  # pragma: no cover - the dev extra has it
    pin = None
needs_pin = pytest.mark.skipif(pin is None, reason="needs pinocchio (the robots extra)")
needs_talos = pytest.mark.skipif(
    robots_extra_missing() is not None, reason="needs the robots extra (Talos)"
)

BIPED = resources.files("planner").joinpath("data/biped.urdf").read_text()
LEGS = {s: LegJoints(f"{s}_hip_pitch", f"{s}_knee", f"{s}_ankle_pitch") for s in ("left", "right")}
SPEC = UrdfSpec(left=LEGS["left"], right=LEGS["right"])
# the same legs with their yaw and roll joints: the model gets its lateral fields
LATERAL_LEGS = {
    s: LegJoints(
        f"{s}_hip_pitch", f"{s}_knee", f"{s}_ankle_pitch",
        hip_yaw=f"{s}_hip_yaw", hip_roll=f"{s}_hip_roll", ankle_roll=f"{s}_ankle_roll",
    )
    for s in ("left", "right")
}  # fmt: skip
LATERAL = UrdfSpec(left=LATERAL_LEGS["left"], right=LATERAL_LEGS["right"])


def _sagittal_reference(
    xml: str, q_urdf: dict[str, float], trunk: str | None = None
) -> tuple[np.ndarray, float, float, np.ndarray]:
    """pinocchio on the whole URDF: CoM [x, z], centroidal I_yy, total mass, and the hip
    pitch axis [x, z] of the left leg, in the trunk frame."""
    model = pin.buildModelFromXML(xml, pin.JointModelFreeFlyer())
    data = model.createData()
    q = pin.neutral(model)
    for name, v in q_urdf.items():
        if name.startswith("_"):
            continue
        q[model.joints[model.getJointId(name)].idx_q] = v
    com = pin.centerOfMass(model, data, q)
    pin.ccrba(model, data, q, np.zeros(model.nv))
    hip = data.oMi[model.getJointId(q_urdf.get("_hip", "left_hip_pitch"))].translation
    return com[[0, 2]], float(data.Ig.inertia[1, 1]), pin.computeTotalMass(model), hip[[0, 2]]


def _sagittal_model(robot, hip_xz, joints: dict[str, tuple[float, float, float]]):
    """The 7-link model's CoM [x, z] and pitch inertia about it, trunk upright, joints as
    the contract reads them (hip, knee, ankle per side)."""
    legs = {s: angles_from_joints(0.0, JointAngles(*joints[s])) for s in ("left", "right")}
    pose = Pose(hip_xz[0], hip_xz[1], 0.0, legs["left"], legs["right"])
    cx, cz = center_of_mass(robot, pose)
    inertia = 0.0
    for ls in link_states(robot, pose):
        x, z = ls.com()
        inertia += ls.link.inertia + ls.link.mass * ((x - cx) ** 2 + (z - cz) ** 2)
    return np.array([cx, cz]), inertia


@needs_pin
def test_biped_lengths_masses_limits_and_outlines():
    r = reduce_urdf(BIPED, SPEC)
    assert (r.thigh_length, r.shank_length, r.ankle_height) == pytest.approx((0.30, 0.28, 0.08))
    # hip yaw and roll bodies ride on the pelvis (before the hip pitch): trunk; the ankle
    # roll body rides on the foot
    assert r.links.trunk.mass == pytest.approx(8 + 15 + 2 * 2 + 2 * (0.5 + 0.7))
    assert (r.links.thigh.mass, r.links.shank.mass, r.links.foot.mass) == pytest.approx(
        (4.0, 3.0, 1.5)
    )
    assert r.links.shank.com == pytest.approx((0.005, -0.12))
    assert r.links.foot.com == pytest.approx(((0.3 * 0 + 1.2 * 0.03) / 1.5, 1.2 * -0.05 / 1.5))
    # the foot box (0.22 long, 0.05 high, centre 3 cm ahead, 5.5 cm below the ankle) exactly
    assert r.foot == Foot(pytest.approx(0.08), pytest.approx(0.14))
    foot = sorted(r.outlines.foot)
    assert np.asarray(foot) == pytest.approx(
        np.array([(-0.08, -0.08), (-0.08, -0.03), (0.14, -0.08), (0.14, -0.03)])
    )
    thigh = np.asarray(r.outlines.thigh)
    assert thigh.min(axis=0) == pytest.approx((-0.05, -0.32))
    assert thigh.max(axis=0) == pytest.approx((0.05, 0.02))
    # the shank's cylinder (r 4 cm) and knee sphere (r 4.5 cm): contained, by 2 % at most
    shank = np.asarray(r.outlines.shank)
    assert 0.04 <= -shank[:, 0].min() and shank[:, 0].max() <= 0.045 / math.cos(math.pi / 16)
    assert shank[:, 1].max() == pytest.approx(0.045 / math.cos(math.pi / 16))
    # ranges as the contract reads them; the right knee turns about -y: [-2.5, 0.05] -> its
    # mirror, intersected with the left knee's [-0.05, 2.5]
    assert r.joint_limits.hip == pytest.approx((-2.0, 0.6))
    assert r.joint_limits.knee == pytest.approx((-0.05, 2.5))
    assert r.joint_limits.ankle == pytest.approx((-1.2, 0.7))
    assert (r.speed_limits.hip, r.speed_limits.knee, r.speed_limits.ankle) == (6.0, 7.0, 6.0)
    assert (r.torque_limits.hip, r.torque_limits.knee, r.torque_limits.ankle) == (
        120.0,
        150.0,
        90.0,
    )
    assert "right_knee" in r.notes["joint_limits"]
    # nominal height: hip over the ankle, knee bent 50 deg (law of cosines)
    d = math.sqrt(0.3**2 + 0.28**2 + 2 * 0.3 * 0.28 * math.cos(math.radians(50)))
    assert r.hip_height_nominal == pytest.approx(0.08 + d)


@needs_pin
@pytest.mark.parametrize(
    "posture",
    [
        {},  # the reference posture
        {"left_shoulder_pitch": -0.7, "right_shoulder_pitch": 0.4},  # arms lumped where held
    ],
)
def test_biped_whole_body_com_and_centroidal_inertia_agree_with_pinocchio(posture):
    r = reduce_urdf(
        BIPED, UrdfSpec(left=LEGS["left"], right=LEGS["right"], reference_posture=posture)
    )
    com, inertia, mass, hip = _sagittal_reference(BIPED, posture)
    straight = {s: (0.0, 0.0, 0.0) for s in ("left", "right")}
    c7, i7 = _sagittal_model(r, hip, straight)
    assert r.total_mass == pytest.approx(mass, abs=1e-12)
    assert c7 == pytest.approx(com, abs=1e-9)
    assert i7 == pytest.approx(inertia, abs=1e-9)


@needs_pin
def test_biped_bent_posture_agrees_with_pinocchio_sign_conventions_included():
    """Knees bent, hips and ankles flexed: the contract's joints (rotation about +y) are
    pinocchio's for +y axes and the opposite for the right knee (axis -y)."""
    r = reduce_urdf(BIPED, SPEC)
    hip, knee, ankle = -0.45, 0.9, -0.45  # a half-sitting, contract readings
    q = {
        "left_hip_pitch": hip,
        "left_knee": knee,
        "left_ankle_pitch": ankle,
        "right_hip_pitch": hip,
        "right_knee": -knee,  # axis -y
        "right_ankle_pitch": ankle,
    }
    com, inertia, _, hip_xz = _sagittal_reference(BIPED, q)
    c7, i7 = _sagittal_model(r, hip_xz, {s: (hip, knee, ankle) for s in ("left", "right")})
    assert c7 == pytest.approx(com, abs=1e-9)
    assert i7 == pytest.approx(inertia, abs=1e-9)
    # and the bend moves the CoM: the comparison is not of two constants
    com0, *_ = _sagittal_reference(BIPED, {})
    assert abs(com[0] - com0[0]) > 0.01


@needs_talos
def test_talos_reduction_agrees_with_pinocchio_and_its_urdf():
    talos = get_builtin("talos")
    # numbers of talos_reduced.urdf: hip->knee 0.380, knee->ankle 0.325, sole frame 0.107 m
    # below the ankle (its collision mesh reaches 0.1074); limits of leg_*_3/4/5_joint
    assert (talos.thigh_length, talos.shank_length) == pytest.approx((0.38, 0.325))
    assert talos.ankle_height == pytest.approx(0.1074, abs=5e-4)
    assert talos.joint_limits.hip == pytest.approx((-2.095, 0.7))
    assert talos.joint_limits.knee == pytest.approx((0.0, 2.618))
    assert talos.joint_limits.ankle == pytest.approx((-1.309, 0.768))
    assert (talos.speed_limits.hip, talos.speed_limits.knee, talos.speed_limits.ankle) == (
        5.8,
        7.0,
        5.8,
    )
    assert (talos.torque_limits.hip, talos.torque_limits.knee, talos.torque_limits.ankle) == (
        160.0,
        300.0,
        160.0,
    )
    from planner.robot.builtin import TALOS_SRDF, TALOS_URDF, _half_sitting, _share_dir

    share = _share_dir()
    xml = open(f"{share}/{TALOS_URDF}", encoding="utf-8").read()
    hs = _half_sitting(f"{share}/{TALOS_SRDF}")
    arms = {k: v for k, v in hs.items() if not k.startswith("leg_")}
    com, inertia, mass, hip = _sagittal_reference(xml, {**arms, "_hip": "leg_left_3_joint"})
    c7, i7 = _sagittal_model(talos, hip, {s: (0.0, 0.0, 0.0) for s in ("left", "right")})
    assert talos.total_mass == pytest.approx(mass, abs=1e-9)
    assert c7 == pytest.approx(com, abs=1e-9)
    assert i7 == pytest.approx(inertia, abs=1e-9)


def _legs(**over: str) -> UrdfSpec:
    left = LegJoints(**{**LEGS["left"].__dict__, **over})
    return UrdfSpec(left=left, right=LEGS["right"])


def _edit(pattern: str, repl: str, count: int = 1, xml: str = BIPED) -> str:
    """``xml`` (the packaged biped) with ``count`` matches of ``pattern`` replaced."""
    out, n = re.subn(pattern, repl, xml, count=count, flags=re.S)
    assert n == count
    return out


@needs_pin
@pytest.mark.parametrize(
    ("xml", "spec", "loc", "words"),
    [
        ("<robot name='x'><link", SPEC, ("urdf",), "not XML"),
        ("<sdf version='1.6'/>", SPEC, ("urdf",), "not <robot>"),
        (BIPED, _legs(knee="left_knee_pitch"), ("legs", "left", "knee"), "not found"),
        (BIPED, _legs(hip="left_hip_roll"), ("legs", "left", "hip"), "not parallel"),
        (BIPED, _legs(knee="waist"), ("legs", "left", "knee"), "not a revolute"),
        (BIPED, _legs(hip="left_knee", knee="left_hip_pitch"), ("legs", "left", "knee"), "follow"),
        (
            _edit(r'(<link name="left_shank">\s*)<inertial>.*?</inertial>', r"\1"),
            SPEC,
            ("links", "shank", "mass"),
            "no inertia",
        ),
        (  # the knee's range excludes the straight leg
            _edit(r'lower="-0.05" upper="2.5"', 'lower="0.1" upper="2.5"'),
            SPEC,
            ("legs", "left", "knee"),
            "cannot reach its reference posture",
        ),
        (  # the knee ahead of the hip: the leg is not straight at 0
            _edit(
                r'<origin xyz="0 0 -0.3"/><axis xyz="0 1 0"/>',
                '<origin xyz="0.03 0 -0.3"/><axis xyz="0 1 0"/>',
            ),
            SPEC,
            ("legs", "left", "knee"),
            "not straight",
        ),
        (  # one leg longer than the other
            _edit(
                r'(name="right_knee".*?)<origin xyz="0 0 -0.3"/>', r'\1<origin xyz="0 0 -0.32"/>'
            ),
            SPEC,
            ("legs",),
            "legs differ",
        ),
        (  # a tilted right ankle axis
            _edit(r'(name="right_ankle_pitch".*?)<axis xyz="0 1 0"/>', r'\1<axis xyz="0.2 1 0"/>'),
            SPEC,
            ("legs", "right", "ankle"),
            "not parallel",
        ),
        (
            BIPED,
            UrdfSpec(**{**SPEC.__dict__, "reference_posture": {"nope": 1.0}}),
            ("reference_posture", "nope"),
            "no movable joint",
        ),
        (
            BIPED,
            UrdfSpec(**{**SPEC.__dict__, "reference_posture": {"left_shoulder_pitch": 2.0}}),
            ("reference_posture", "left_shoulder_pitch"),
            "cannot reach its reference posture",
        ),
        (
            BIPED,
            UrdfSpec(**{**SPEC.__dict__, "trunk_link": "left_foot"}),
            ("trunk_link",),
            "below a leg",
        ),
        (  # the walking posture's ankle (-0.41 rad at a 50 deg knee) past a -0.3 rad limit
            _edit(r'lower="-1.2" upper="0.7"', 'lower="-0.3" upper="0.7"', count=2),
            SPEC,
            ("hip_height_nominal",),
            "cannot reach the walking posture",
        ),
    ],
)
def test_unusable_urdfs_are_refused_naming_what_is_wrong(xml, spec, loc, words):
    with pytest.raises(RobotModelError) as ei:
        reduce_urdf(xml, spec)
    assert ei.value.loc == loc
    assert words in ei.value.msg


@needs_pin
def test_request_urdf_reads_no_mesh_and_says_which_outline_is_missing(tmp_path):
    (tmp_path / "foot.stl").write_text("solid x\nendsolid x\n")
    xml = _edit(
        r'(<link name="left_foot">.*?<collision>.*?)<geometry>.*?</geometry>',
        r'\1<geometry><mesh filename="foot.stl"/></geometry>',
    )
    xml = _edit(
        r'(<link name="right_foot">.*?<collision>.*?)<geometry>.*?</geometry>',
        r'\1<geometry><mesh filename="/etc/passwd"/></geometry>',
        xml=xml,
    )
    with pytest.raises(RobotModelError) as ei:
        reduce_urdf(xml, SPEC)
    assert ei.value.loc == ("outlines", "foot")
    assert "left_foot" in ei.value.msg and "never from a request" in ei.value.msg
    # the caller's outline and foot complete it
    plate = ((-0.08, -0.08), (0.14, -0.08), (0.14, -0.03), (-0.08, -0.03))
    r = reduce_urdf(xml, UrdfSpec(**{**SPEC.__dict__, "outlines": {"foot": plate}}))
    assert r.ankle_height == pytest.approx(0.08) and r.foot == Foot(0.08, 0.14)


def test_hull_of_many_points_is_a_containing_24_gon():
    a = np.linspace(0, 2 * np.pi, 500, endpoint=False)
    circle = np.c_[0.1 * np.cos(a), 0.05 + 0.1 * np.sin(a)]
    poly = np.asarray(hull(circle))
    assert len(poly) == 24
    from scipy.spatial import ConvexHull

    eq = ConvexHull(poly).equations  # n . p + d <= 0 inside
    assert (circle @ eq[:, :2].T + eq[:, 2] <= 1e-9).all()  # every point (to the 1e-9 rounding)
    # tight: the simplification adds little beyond the circle (a regular 24-gon: 0.9 %)
    assert np.linalg.norm(poly - [0, 0.05], axis=1).max() <= 0.1 * 1.02


def test_without_the_robots_extra_talos_is_named_unavailable_not_unknown(monkeypatch):
    import warnings

    import planner.robot.builtin
    from app.main import create_app
    from app.settings import defaults
    from planner.answer.schemas import to_problem
    from planner.api import parse_request
    from planner.errors import Problem

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from fastapi.testclient import TestClient

    missing = "needs pip install 'stepover[robots]' (example-robot-data and pin)"
    monkeypatch.setattr(planner.robot.builtin, "robots_extra_missing", lambda: missing)
    api = TestClient(create_app(defaults(workers=1)))
    doc = api.get("/v1/robots").json()
    assert [r["name"] for r in doc["robots"]] == ["hrp2"]
    assert doc["unavailable"] == {"talos": missing}
    r = api.get("/v1/robots/talos")
    assert r.status_code == 404 and r.json()["type"].endswith("/robot-unavailable")
    assert "stepover[robots]" in r.json()["detail"]
    # a plan request naming it: valid JSON, a robot this install cannot build -> 422
    req = parse_request(
        {"obstacle": {"height": 0.1, "width": 0.05, "distance": 1.0}, "robot": "talos"}
    )
    with pytest.raises(RobotModelError) as ei:
        to_problem(req)
    assert ei.value.loc == ("robot",) and "stepover[robots]" in ei.value.msg
    from planner.api import feasibility

    with pytest.raises(Problem) as pi:
        feasibility(req)
    assert pi.value.status == 422 and pi.value.slug == "invalid-robot"


@needs_pin
def test_trunk_link_sets_the_frame_when_the_root_is_not_the_trunk():
    """A root link above the pelvis, turned 90 deg about z (a map or odometry frame): the
    pitch axes are then not its y axis, unless the trunk link is named."""
    xml = BIPED.replace(
        '<link name="pelvis">',
        '<link name="odom"/><joint name="odom_to_pelvis" type="fixed"><parent link="odom"/>'
        '<child link="pelvis"/><origin xyz="1 2 0.9" rpy="0 0 1.5707963267948966"/></joint>'
        '<link name="pelvis">',
    )
    with pytest.raises(RobotModelError) as ei:
        reduce_urdf(xml, SPEC)
    assert "not parallel" in ei.value.msg
    rooted = reduce_urdf(xml, UrdfSpec(**{**SPEC.__dict__, "trunk_link": "pelvis"}))
    plain = reduce_urdf(BIPED, SPEC)
    for name in ("thigh_length", "shank_length", "ankle_height", "hip_height_nominal"):
        assert getattr(rooted, name) == pytest.approx(getattr(plain, name), abs=1e-12)
    for link in ("trunk", "thigh", "shank", "foot"):
        a, b = getattr(rooted.links, link), getattr(plain.links, link)
        assert (a.mass, *a.com, a.inertia) == pytest.approx((b.mass, *b.com, b.inertia), abs=1e-12)
    # the torso (fixed 0.1 m above the pelvis, same axes) as the trunk frame: the same model
    torso = reduce_urdf(BIPED, UrdfSpec(**{**SPEC.__dict__, "trunk_link": "torso"}))
    assert torso.links.trunk.com == pytest.approx(plain.links.trunk.com, abs=1e-12)


# The lateral fields (frontal) -------------------------------------------------------------
def _joints(xml: str) -> dict[str, ET.Element]:
    return {str(j.get("name")): j for j in ET.fromstring(xml).findall("joint")}


def _vec(el: ET.Element | None, attr: str) -> np.ndarray:
    return np.fromstring((el.get(attr) if el is not None else None) or "0 0 0", sep=" ")


def _limit(j: ET.Element) -> tuple[float, float, float, float]:
    lim = j.find("limit")
    assert lim is not None
    return tuple(float(lim.get(k, "0")) for k in ("lower", "upper", "velocity", "effort"))  # type: ignore[return-value]


def _centre(xml: str, joint: str) -> np.ndarray:
    """A joint's centre in the root link's frame, summing the origins up the tree (the
    chains read here have no rotated origin: checked)."""
    joints = _joints(xml)
    by_child = {str(j.find("child").get("link")): j for j in joints.values()}  # type: ignore[union-attr]
    p, j = np.zeros(3), joints[joint]
    while True:
        o = j.find("origin")
        assert not _vec(o, "rpy").any()
        p = p + _vec(o, "xyz")
        parent = str(j.find("parent").get("link"))  # type: ignore[union-attr]
        if parent not in by_child:
            return p
        j = by_child[parent]


def _binary_stl_vertices(path: str, scale: np.ndarray) -> np.ndarray:
    data = open(path, "rb").read()
    n = int(np.frombuffer(data[80:84], "<u4")[0])
    rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    assert 84 + n * rec.itemsize == len(data)
    return np.frombuffer(data[84:], rec)["v"].reshape(-1, 3) * scale


@needs_talos
def test_talos_lateral_fields_are_its_urdfs():
    from planner.robot.builtin import TALOS_URDF, _share_dir

    talos = get_builtin("talos")
    f = talos.frontal
    assert f is not None
    share = _share_dir()
    xml = open(f"{share}/{TALOS_URDF}", encoding="utf-8").read()
    joints = _joints(xml)
    # 1 = hip yaw (z), 2 = hip roll (x), 3 = hip pitch, 4 = knee, 5 = ankle pitch (y), 6 =
    # ankle roll (x), on both legs, as the URDF's axes say
    for side in ("left", "right"):
        axes = [_vec(joints[f"leg_{side}_{i}_joint"].find("axis"), "xyz") for i in range(1, 7)]
        assert [a.tolist() for a in axes] == [[0, 0, 1], [1, 0, 0], *[[0, 1, 0]] * 3, [1, 0, 0]]
    # hips at y = +-0.085 (leg_*_1_joint), nothing lateral below: ankles there too
    hip = {s: _centre(xml, f"leg_{s}_3_joint") for s in ("left", "right")}
    ankle = {s: _centre(xml, f"leg_{s}_5_joint") for s in ("left", "right")}
    assert hip["left"][1] == pytest.approx(0.085) and hip["right"][1] == pytest.approx(-0.085)
    assert f.hip_width == pytest.approx(hip["left"][1] - hip["right"][1], abs=1e-12)
    assert f.step_width == pytest.approx(ankle["left"][1] - ankle["right"][1], abs=1e-12)
    assert f.hip_width == f.step_width == pytest.approx(0.17)
    # the sole: leg_left_6_link's collision mesh (origin 0, at the ankle centre, scale 1)
    link = next(
        ln for ln in ET.fromstring(xml).findall("link") if ln.get("name") == "leg_left_6_link"
    )
    mesh = link.find("collision/geometry/mesh")
    assert mesh is not None and not _vec(link.find("collision/origin"), "xyz").any()
    path = str(mesh.get("filename")).replace("package://", f"{share}/")
    v = _binary_stl_vertices(path, _vec(mesh, "scale"))
    assert f.inner == pytest.approx(-v[:, 1].min(), abs=1e-9)  # toward -y: the walking line
    assert f.outer == pytest.approx(v[:, 1].max(), abs=1e-9)
    assert (f.inner, f.outer) == pytest.approx((0.0672, 0.0672), abs=1e-4)
    # the ankle pitch's housing (leg_left_5_link) reaches further out, above the sole: left out
    assert "0.1141 m" in talos.notes["foot.inner, foot.outer"]
    # ranges, speeds and efforts of the URDF: the left leg's as they are (axes +z, +x), the
    # right leg's its mirror
    for kind, i in (("hip_yaw", 1), ("hip_roll", 2), ("ankle_roll", 6)):
        lo, hi, v_l, e_l = _limit(joints[f"leg_left_{i}_joint"])
        rlo, rhi, v_r, e_r = _limit(joints[f"leg_right_{i}_joint"])
        j = getattr(f, kind)
        assert (j.low, j.high) == (lo, hi)
        assert j.range("right") == (rlo, rhi)
        assert (j.speed, j.torque) == (min(v_l, v_r), min(e_l, e_r))
    assert (f.hip_yaw.low, f.hip_yaw.high) == pytest.approx((math.radians(-20), math.radians(90)))
    assert "agree" in talos.notes["joint_limits.hip_yaw, hip_roll, ankle_roll"]


@needs_pin
def test_biped_lateral_fields():
    r = reduce_urdf(BIPED, LATERAL)
    f = r.frontal
    assert f is not None and reduce_urdf(BIPED, SPEC).frontal is None
    # hip yaw joints at y = +-0.1, nothing lateral below; the foot box 0.12 wide, centred
    assert (f.hip_width, f.step_width) == pytest.approx((0.2, 0.2))
    assert (f.inner, f.outer) == pytest.approx((0.06, 0.06))
    joints = _joints(BIPED)
    for kind in ("hip_yaw", "hip_roll", "ankle_roll"):
        lo, hi, v, e = _limit(joints[f"left_{kind}"])
        j = getattr(f, kind)
        assert (j.low, j.high, j.speed, j.torque) == (lo, hi, v, e)
        assert j.range("right") == pytest.approx(_limit(joints[f"right_{kind}"])[:2])
    # the sagittal model is the same
    plain = reduce_urdf(BIPED, SPEC)
    assert replace(r, frontal=None) == plain
    # the caller's step width and sole
    given = reduce_urdf(
        BIPED, replace(LATERAL, step_width=0.25, foot_inner=0.05, foot_outer=0.07)
    ).frontal
    assert given is not None
    assert (given.step_width, given.inner, given.outer) == (0.25, 0.05, 0.07)


@needs_pin
@pytest.mark.parametrize(
    ("spec", "loc", "words"),
    [
        (  # only some of the yaw and roll joints
            UrdfSpec(
                left=replace(LATERAL_LEGS["left"], ankle_roll=None),
                right=replace(LEGS["right"], hip_roll="right_hip_roll"),
            ),
            ("legs", "left", "ankle_roll"),
            "missing: left.ankle_roll, right.hip_yaw, right.ankle_roll",
        ),
        (
            replace(LATERAL, left=replace(LATERAL_LEGS["left"], hip_roll="left_hip_rol")),
            ("legs", "left", "hip_roll"),
            "not found",
        ),
        (  # a pitch joint named as a roll joint
            replace(LATERAL, right=replace(LATERAL_LEGS["right"], ankle_roll="right_ankle_pitch")),
            ("legs",),
            "twelve distinct",
        ),
        (  # the right hip roll named as the left's
            replace(LATERAL, left=replace(LATERAL_LEGS["left"], hip_roll="right_hip_roll")),
            ("legs",),
            "twelve distinct",
        ),
        (  # the other leg's
            replace(
                LATERAL,
                left=replace(LATERAL_LEGS["left"], hip_roll="right_hip_roll"),
                right=replace(LATERAL_LEGS["right"], hip_roll="left_hip_roll"),
            ),
            ("legs", "left", "hip_roll"),
            "does not lie on the left leg",
        ),
        (  # a yaw joint turning about x
            replace(
                LATERAL,
                left=replace(
                    LATERAL_LEGS["left"], hip_yaw="left_hip_roll", hip_roll="left_hip_yaw"
                ),
            ),
            ("legs", "left", "hip_yaw"),
            "turns about [1.0, 0.0, 0.0]",
        ),
        (replace(SPEC, step_width=0.2), ("step_width",), "lateral field"),
        (replace(LATERAL, foot_inner=0.05), ("foot", "outer"), "go together"),
        (  # the roll joints are 0 in the reference posture
            replace(LATERAL, reference_posture={"left_hip_roll": 0.1}),
            ("reference_posture", "left_hip_roll"),
            "by definition",
        ),
        (  # the soles would overlap
            replace(LATERAL, step_width=0.1),
            ("step_width",),
            "overlap",
        ),
    ],
)
def test_unusable_lateral_joints_are_refused_naming_what_is_wrong(spec, loc, words):
    with pytest.raises(RobotModelError) as ei:
        reduce_urdf(BIPED, spec)
    assert ei.value.loc == loc
    assert words in ei.value.msg


@needs_pin
def test_a_roll_axis_along_minus_x_flips_the_range_and_the_legs_must_agree():
    # the left hip roll turned about -x with the range [-0.1, 0.4]: as the contract reads
    # it (about +x), [-0.4, 0.1]; the right hip roll (+x) [-0.1, 0.4] is its mirror
    xml = _edit(
        r'(name="left_hip_roll".*?)<axis xyz="1 0 0"/>\s*<limit lower="-0.4" upper="0.4"',
        r'\1<axis xyz="-1 0 0"/><limit lower="-0.1" upper="0.4"',
    )
    xml = _edit(
        r'(name="right_hip_roll".*?<axis xyz="1 0 0"/>\s*)<limit lower="-0.4" upper="0.4"',
        r'\1<limit lower="-0.1" upper="0.4"',
        xml=xml,
    )
    r = reduce_urdf(xml, LATERAL)
    assert r.frontal is not None
    assert (r.frontal.hip_roll.low, r.frontal.hip_roll.high) == pytest.approx((-0.4, 0.1))
    note = r.notes["joint_limits.hip_yaw, hip_roll, ankle_roll"]
    assert "signs flipped: ['left_hip_roll']" in note and "agree" in note
    # the right leg alone changed: the two disagree, the left's range intersected with the
    # right's mirror ([-0.4, 0.1] -> [-0.1, 0.4], with [-0.4, 0.4]), and said
    lone = _edit(
        r'(name="right_hip_roll".*?<axis xyz="1 0 0"/>\s*)<limit lower="-0.4" upper="0.4"',
        r'\1<limit lower="-0.4" upper="0.1"',
    )
    r = reduce_urdf(lone, LATERAL)
    assert r.frontal is not None
    assert (r.frontal.hip_roll.low, r.frontal.hip_roll.high) == pytest.approx((-0.1, 0.4))
    assert "the legs disagree" in r.notes["joint_limits.hip_yaw, hip_roll, ankle_roll"]
    # a tilted roll axis is refused
    tilted = _edit(r'(name="left_ankle_roll".*?)<axis xyz="1 0 0"/>', r'\1<axis xyz="1 0 0.01"/>')
    with pytest.raises(RobotModelError) as ei:
        reduce_urdf(tilted, LATERAL)
    assert ei.value.loc == ("legs", "left", "ankle_roll") and "within 1 mrad" in ei.value.msg


@needs_pin
def test_a_lateral_offset_is_the_leg_planes_tilt_in_the_notes():
    # the left and right ankles 2 cm outward of the hips: hip width kept, step width wider
    xml = _edit(
        r'(name="left_ankle_pitch".*?)<origin xyz="0 0 -0.28"/>', r'\1<origin xyz="0 0.02 -0.28"/>'
    )
    xml = _edit(
        r'(name="right_ankle_pitch".*?)<origin xyz="0 0 -0.28"/>',
        r'\1<origin xyz="0 -0.02 -0.28"/>',
        xml=xml,
    )
    r = reduce_urdf(xml, LATERAL)
    assert r.frontal is not None
    assert (r.frontal.hip_width, r.frontal.step_width) == pytest.approx((0.2, 0.24))
    tilt = math.degrees(math.atan2(0.02, 0.58))
    assert f"tilted {tilt:.2f} deg" in r.notes["frontal reduction"]


@needs_pin
def test_a_request_urdf_with_a_mesh_sole_needs_the_soles_extent():
    xml = BIPED
    for side in ("left", "right"):
        xml = _edit(
            rf'(<link name="{side}_foot">.*?<collision>.*?)<geometry>.*?</geometry>',
            r'\1<geometry><mesh filename="foot.stl"/></geometry>',
            xml=xml,
        )
    plate = ((-0.08, -0.08), (0.14, -0.08), (0.14, -0.03), (-0.08, -0.03))
    spec = replace(LATERAL, outlines={"foot": plate})
    with pytest.raises(RobotModelError) as ei:
        reduce_urdf(xml, spec)
    assert ei.value.loc == ("foot", "inner")
    assert "never from a request" in ei.value.msg and "left_foot" in ei.value.msg
    r = reduce_urdf(xml, replace(spec, foot_inner=0.05, foot_outer=0.065))
    assert r.frontal is not None and (r.frontal.inner, r.frontal.outer) == (0.05, 0.065)
    # without the lateral joints no sole extent is asked for (a sagittal-only model)
    assert reduce_urdf(xml, replace(SPEC, outlines={"foot": plate})).frontal is None


@needs_pin
def test_a_request_names_the_lateral_joints_and_options():
    from planner.answer.schemas import UrdfRobotIn, resolve_robot

    legs = {s: {k: v for k, v in LATERAL_LEGS[s].__dict__.items()} for s in ("left", "right")}
    robot = UrdfRobotIn.model_validate(
        {
            "urdf": BIPED,
            "legs": legs,
            "step_width": 0.22,
            "foot": {"heel": 0.08, "toe": 0.14, "inner": 0.055, "outer": 0.065},
        }
    )
    r = resolve_robot(robot)
    assert r.frontal is not None
    assert (r.frontal.step_width, r.frontal.inner, r.frontal.outer) == (0.22, 0.055, 0.065)
    assert r.frontal.hip_width == pytest.approx(0.2)
    legs["right"].pop("ankle_roll")
    with pytest.raises(RobotModelError) as ei:
        resolve_robot(UrdfRobotIn.model_validate({"urdf": BIPED, "legs": legs}))
    assert ei.value.loc == ("legs", "right", "ankle_roll")


def _round_trip(r: Any) -> Any:
    return robot_from_dict(json.loads(json.dumps(robot_to_dict(r))))


@needs_pin
def test_biped_lateral_fields_round_trip_through_the_plain_data():
    r = reduce_urdf(BIPED, LATERAL)
    back = _round_trip(r)
    assert back == r and back.frontal == r.frontal and back.notes == r.notes


@needs_talos
def test_talos_round_trips_and_a_cached_talos_without_lateral_fields_is_not_reused(
    tmp_path, monkeypatch
):
    import planner.robot.builtin as builtin

    real = get_builtin("talos")
    assert _round_trip(real) == real and _round_trip(real).frontal == real.frontal
    monkeypatch.setenv("STEPOVER_CACHE_DIR", str(tmp_path))
    # a Talos of the earlier format (no lateral fields) in the cache
    with monkeypatch.context() as m:
        m.setattr(builtin, "TALOS_FORMAT", "1")
        m.setattr(builtin, "_reduce_talos", lambda share, xml: replace(real, frontal=None))
        assert builtin.talos().frontal is None
        assert builtin.talos().frontal is None  # read back from the cache
    # this format does not read it: reduced again, with the lateral fields, and cached
    fresh = builtin.talos()
    assert fresh == real and fresh.frontal == real.frontal
    assert len(list(tmp_path.glob("talos-*[0-9a-f].json"))) == 2

    def boom(share: str, xml: str) -> Any:
        raise AssertionError("reduced again")

    monkeypatch.setattr(builtin, "_reduce_talos", boom)
    cached = builtin.talos()
    assert cached == real and cached.frontal == real.frontal
