"""planner.robot.urdf: a URDF reduced to the planar 7-link model, checked against pinocchio on the
whole robot (CoM, centroidal pitch inertia), in the reference posture and bent, with the sign
conventions made explicit; and every refusal a URDF can earn.

The test biped (planner/data/biped.urdf) has hip yaw/roll before the hip pitch, an ankle roll
after the ankle pitch, arms, rotated inertias, and a right knee turning about -y. Talos comes
from example-robot-data (the test extra)."""

from __future__ import annotations

import math
import re
from importlib import resources

import numpy as np
import pinocchio as pin
import pytest

from planner.robot.builtin import get_builtin
from planner.robot.kinematics import LegJoints as JointAngles
from planner.robot.kinematics import Pose, angles_from_joints, center_of_mass, link_states
from planner.robot.model import Foot, RobotModelError
from planner.robot.outline import hull
from planner.robot.urdf import LegJoints, UrdfSpec, reduce_urdf

BIPED = resources.files("planner").joinpath("data/biped.urdf").read_text()
LEGS = {s: LegJoints(f"{s}_hip_pitch", f"{s}_knee", f"{s}_ankle_pitch") for s in ("left", "right")}
SPEC = UrdfSpec(left=LEGS["left"], right=LEGS["right"])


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


def _edit(pattern: str, repl: str, count: int = 1) -> str:
    out, n = re.subn(pattern, repl, BIPED, count=count, flags=re.S)
    assert n == count
    return out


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


def test_request_urdf_reads_no_mesh_and_says_which_outline_is_missing(tmp_path):
    (tmp_path / "foot.stl").write_text("solid x\nendsolid x\n")
    xml = _edit(
        r'(<link name="left_foot">.*?<collision>.*?)<geometry>.*?</geometry>',
        r'\1<geometry><mesh filename="foot.stl"/></geometry>',
    )
    xml = re.sub(
        r'(<link name="right_foot">.*?<collision>.*?)<geometry>.*?</geometry>',
        r'\1<geometry><mesh filename="/etc/passwd"/></geometry>',
        xml,
        count=1,
        flags=re.S,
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
