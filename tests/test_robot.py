"""The built-in HRP-2 model and the validation of robot models (planner.robot).

Reference numbers (HRP-2, public sources, gathered in the project's reference notes):
- thigh 0.30 m, shank 0.30 m, ankle height 0.105 m: jrl-walkgen ``src/HRP2Specificities.xml``
  (2006 robot-validated version);
- foot: ankle 0.105 m in front of the heel, 0.1356 m behind the toe tip (the November 2006
  step-over planner);
- link masses lumped from the public ``hrp2_14`` model: trunk 44.635, thigh 2.076, shank 1.748,
  foot 2.293 kg, total 44.635 + 2 (2.076 + 1.748 + 2.293) = 56.869 kg;
- half-sitting: joints hip -26 deg, knee +50 deg, ankle -24 deg, i.e. absolute thigh +26 deg and
  shank -24 deg; hip height 0.105 + 0.3 cos 24 deg + 0.3 cos 26 deg = 0.6487 m; CoM height
  0.814 m (the cart-table zc of Kajita et al. 2003 / jrl-walkgen);
- knee minimum flexion q_min = 15 deg (the 2006 feasibility check);
- lower-leg outline l1..l7 after Guan et al. (IROS 2004).
Link CoMs and inertias are not public: the model must mark them "STAND-IN".
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import pytest

from planner.robot.builtin import get_builtin
from planner.robot.model import (
    Foot,
    RobotModel,
    RobotModelError,
    com_height_standing,
    robot_from_dict,
    robot_to_dict,
    standing_angles,
)

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def hrp2() -> RobotModel:
    return get_builtin("hrp2")


# The built-in model -------------------------------------------------------------------
def test_geometry_values(hrp2: RobotModel) -> None:
    # jrl-walkgen HRP2Specificities.xml (2006) and the Nov. 2006 step-over planner.
    assert hrp2.name == "hrp2"
    assert hrp2.thigh_length == 0.30
    assert hrp2.shank_length == 0.30
    assert hrp2.ankle_height == 0.105
    assert hrp2.foot == Foot(heel=0.105, toe=0.1356)
    assert hrp2.leg_reach == pytest.approx(0.60, abs=1e-15)
    assert hrp2.knee_min == pytest.approx(15.0 * DEG, abs=1e-15)


def test_masses(hrp2: RobotModel) -> None:
    # public hrp2_14 link masses lumped into 7 links; 44.635 + 2*(2.076+1.748+2.293) = 56.869
    ln = hrp2.links
    assert (ln.trunk.mass, ln.thigh.mass, ln.shank.mass, ln.foot.mass) == (
        44.635,
        2.076,
        1.748,
        2.293,
    )
    assert hrp2.total_mass == pytest.approx(56.869, abs=1e-9)


def test_hip_height_half_sitting(hrp2: RobotModel) -> None:
    # 0.105 + 0.3 cos 24° + 0.3 cos 26° = 0.648653... (printed as 0.6487 m)
    expected = 0.105 + 0.3 * math.cos(24 * DEG) + 0.3 * math.cos(26 * DEG)
    assert hrp2.hip_height_nominal == pytest.approx(expected, abs=1e-12)
    assert hrp2.hip_height_nominal == pytest.approx(0.6487, abs=5e-5)  # 4 printed decimals


def test_com_height_half_sitting(hrp2: RobotModel) -> None:
    # Whole-body CoM 0.814 m in half-sitting (absolute thigh +26°, shank -24°, feet flat).
    z = com_height_standing(hrp2, hrp2.hip_height_nominal, (26 * DEG, -24 * DEG))
    assert z == pytest.approx(0.814, abs=1e-6)


def test_com_height_independent_sum(hrp2: RobotModel) -> None:
    # The same 0.814 m from an explicit sum over the 7 links written here (not the model's
    # helper): z_i = origin_z + sin(phi) com_x + cos(phi) com_z for each link.
    ln = hrp2.links
    zh = hrp2.hip_height_nominal
    th, sh = 26 * DEG, -24 * DEG
    z_knee = zh - 0.3 * math.cos(th)
    terms = [
        (ln.trunk.mass, zh + ln.trunk.com[1]),
        (2 * ln.thigh.mass, zh + math.sin(th) * ln.thigh.com[0] + math.cos(th) * ln.thigh.com[1]),
        (
            2 * ln.shank.mass,
            z_knee + math.sin(sh) * ln.shank.com[0] + math.cos(sh) * ln.shank.com[1],
        ),
        (2 * ln.foot.mass, 0.105 + ln.foot.com[1]),
    ]
    z = sum(m * zi for m, zi in terms) / 56.869
    assert z == pytest.approx(0.814, abs=1e-6)


def test_standing_angles_straight_above(hrp2: RobotModel) -> None:
    # standing_angles puts the hip exactly above the ankle: sin(thigh) 0.3 + sin(shank) 0.3 = 0
    th, sh = standing_angles(hrp2, hrp2.hip_height_nominal)
    assert 0.3 * math.sin(th) + 0.3 * math.sin(sh) == pytest.approx(0.0, abs=1e-12)
    assert 0.105 + 0.3 * math.cos(th) + 0.3 * math.cos(sh) == pytest.approx(
        hrp2.hip_height_nominal, abs=1e-12
    )
    assert th > 0 > sh  # knee bent forward


def test_outlines(hrp2: RobotModel) -> None:
    # Guan et al. (IROS 2004): knee cap on r = 0.118 m at 60°, 30°, 0°, shin, calf.
    assert hrp2.outlines.shank == (
        (0.0590, 0.1022),
        (0.1022, 0.0590),
        (0.1180, 0.0),
        (0.0772, -0.2253),
        (-0.0772, -0.2492),
        (-0.0163, -0.0939),
        (-0.0322, -0.0183),
    )
    for p, ang in zip(hrp2.outlines.shank[:3], (60, 30, 0), strict=True):
        assert p == pytest.approx(
            (0.118 * math.cos(ang * DEG), 0.118 * math.sin(ang * DEG)), abs=6e-5
        )
    foot = hrp2.outlines.foot
    xs = [p[0] for p in foot]
    zs = [p[1] for p in foot]
    assert min(xs) == -0.105 and max(xs) == 0.1356  # heel and toe
    assert min(zs) == pytest.approx(-0.105)  # the sole, ankle_height below the ankle


def test_notes_mark_stand_ins(hrp2: RobotModel) -> None:
    notes = hrp2.notes
    stand_ins = [k for k, v in notes.items() if "STAND-IN" in v]
    # link CoMs (thigh/shank, foot, trunk) and the inertias are not public
    assert any("trunk.com" in k for k in stand_ins)
    assert any("foot.com" in k for k in stand_ins)
    assert any("thigh.com" in k for k in stand_ins)
    assert any("shank.com" in k for k in stand_ins)
    assert any("inertia" in k for k in stand_ins)
    # the sourced values are not marked as stand-ins
    for key in ("thigh_length", "shank_length", "ankle_height", "foot", "knee_min"):
        assert key in notes and "STAND-IN" not in notes[key]
    assert "HRP2Specificities" in notes["thigh_length"]


def test_model_is_frozen(hrp2: RobotModel) -> None:
    with pytest.raises(AttributeError):
        hrp2.thigh_length = 0.4  # type: ignore[misc]


def test_unknown_builtin() -> None:
    with pytest.raises(RobotModelError) as ei:
        get_builtin("asimo")
    assert ei.value.loc == ("robot",)
    assert "hrp2" in ei.value.msg


# Dict round trip ----------------------------------------------------------------------
def test_dict_round_trip(hrp2: RobotModel) -> None:
    d = robot_to_dict(hrp2)
    back = robot_from_dict(json.loads(json.dumps(d)))  # through JSON text, as the API does
    assert back == hrp2
    assert back.notes == hrp2.notes
    assert robot_to_dict(back) == d


def test_dict_without_optional_fields(hrp2: RobotModel) -> None:
    d = robot_to_dict(hrp2)
    del d["notes"]
    del d["joint_limits"]  # documented default: HRP-2's limits
    back = robot_from_dict(d)
    assert back.joint_limits == hrp2.joint_limits
    assert back.notes == {}


def test_hrp2_speed_and_torque_limits_from_its_urdf(hrp2: RobotModel) -> None:
    # hrp2_14 URDF <limit velocity effort> of the pitch joints (JOINT2, JOINT3, JOINT4)
    assert hrp2.speed_limits is not None and hrp2.torque_limits is not None
    assert (hrp2.speed_limits.hip, hrp2.speed_limits.knee, hrp2.speed_limits.ankle) == (
        4.42233,
        3.9801,
        5.07937,
    )
    assert (hrp2.torque_limits.hip, hrp2.torque_limits.knee, hrp2.torque_limits.ankle) == (
        151.4,
        168.3,
        131.6,
    )
    assert "URDF" in hrp2.notes["speed_limits"] and "URDF" in hrp2.notes["torque_limits"]


def test_custom_robot_without_speed_or_torque_limits_gets_none_invented(
    hrp2: RobotModel,
) -> None:
    d = robot_to_dict(hrp2)
    del d["speed_limits"]
    d["torque_limits"] = None
    back = robot_from_dict(d)
    assert back.speed_limits is None and back.torque_limits is None
    assert robot_to_dict(back)["speed_limits"] is None


# Bad models ---------------------------------------------------------------------------
Mutator = Callable[[dict[str, Any]], None]


def _set(path: tuple[str, ...], value: Any) -> Mutator:
    def f(d: dict[str, Any]) -> None:
        for p in path[:-1]:
            d = d[p]
        d[path[-1]] = value

    return f


NAN = float("nan")

BAD: list[tuple[str, Mutator, tuple[str | int, ...]]] = [
    ("zero thigh", _set(("thigh_length",), 0.0), ("thigh_length",)),
    ("negative shank", _set(("shank_length",), -0.3), ("shank_length",)),
    ("zero ankle height", _set(("ankle_height",), 0.0), ("ankle_height",)),
    ("absurd thigh", _set(("thigh_length",), 3.0), ("thigh_length",)),
    ("zero heel", _set(("foot", "heel"), 0.0), ("foot", "heel")),
    ("negative toe", _set(("foot", "toe"), -0.1), ("foot", "toe")),
    ("zero trunk mass", _set(("links", "trunk", "mass"), 0.0), ("links", "trunk", "mass")),
    ("negative thigh mass", _set(("links", "thigh", "mass"), -2.0), ("links", "thigh", "mass")),
    ("negative inertia", _set(("links", "shank", "inertia"), -0.01), ("links", "shank", "inertia")),
    ("NaN thigh", _set(("thigh_length",), NAN), ("thigh_length",)),
    ("NaN foot mass", _set(("links", "foot", "mass"), NAN), ("links", "foot", "mass")),
    ("inf trunk mass", _set(("links", "trunk", "mass"), math.inf), ("links", "trunk", "mass")),
    ("NaN com", _set(("links", "trunk", "com"), [0.0, NAN]), ("links", "trunk", "com", 1)),
    ("NaN inertia", _set(("links", "foot", "inertia"), NAN), ("links", "foot", "inertia")),
    ("NaN knee_min", _set(("knee_min",), NAN), ("knee_min",)),
    ("NaN hip height", _set(("hip_height_nominal",), NAN), ("hip_height_nominal",)),
    (
        "NaN outline point",
        _set(("outlines", "shank"), [[0.0, 0.1], [NAN, -0.2]]),
        ("outlines", "shank", 1, 0),
    ),
    (
        "foot outline in front of the ankle",
        _set(("outlines", "foot"), [[0.01, -0.105], [0.2, -0.105], [0.2, -0.07], [0.01, -0.07]]),
        ("outlines", "foot"),
    ),
    (
        "foot outline behind the ankle",
        _set(("outlines", "foot"), [[-0.2, -0.105], [-0.01, -0.105]]),
        ("outlines", "foot"),
    ),
    ("one-point outline", _set(("outlines", "foot"), [[0.0, -0.105]]), ("outlines", "foot")),
    ("empty outline", _set(("outlines", "thigh"), []), ("outlines", "thigh")),
    (
        "repeated consecutive points",
        _set(("outlines", "shank"), [[0.0, 0.1], [0.1, 0.0], [0.1, 0.0], [0.0, -0.2]]),
        ("outlines", "shank"),
    ),
    ("knee_min negative", _set(("knee_min",), -0.1), ("knee_min",)),
    ("knee_min 90 deg", _set(("knee_min",), math.pi / 2), ("knee_min",)),
    # reach with the knee bent by knee_min: 0.105 + 0.6 cos 7.5° = 0.6999 m
    ("hip too high", _set(("hip_height_nominal",), 0.70), ("hip_height_nominal",)),
    ("hip above the straight leg", _set(("hip_height_nominal",), 0.8), ("hip_height_nominal",)),
    ("hip below the ankle", _set(("hip_height_nominal",), 0.1), ("hip_height_nominal",)),
    ("hip limits reversed", _set(("joint_limits", "hip"), [0.7, -2.0]), ("joint_limits", "hip")),
    ("knee limits reversed", _set(("joint_limits", "knee"), [2.6, 0.0]), ("joint_limits", "knee")),
    ("ankle limits equal", _set(("joint_limits", "ankle"), [0.3, 0.3]), ("joint_limits", "ankle")),
    ("limit beyond pi", _set(("joint_limits", "hip"), [-4.0, 0.5]), ("joint_limits", "hip")),
    (
        "knee upper limit below knee_min",
        _set(("joint_limits", "knee"), [-0.1, 0.2]),
        ("joint_limits", "knee"),
    ),
    ("zero hip speed", _set(("speed_limits", "hip"), 0.0), ("speed_limits", "hip")),
    ("NaN knee speed", _set(("speed_limits", "knee"), NAN), ("speed_limits", "knee")),
    ("negative torque", _set(("torque_limits", "ankle"), -5.0), ("torque_limits", "ankle")),
    ("inf torque", _set(("torque_limits", "hip"), math.inf), ("torque_limits", "hip")),
    ("torque not a number", _set(("torque_limits", "knee"), "big"), ("torque_limits", "knee")),
    ("speed limits a list", _set(("speed_limits",), [1.0, 2.0, 3.0]), ("speed_limits",)),
    ("empty name", _set(("name",), ""), ("name",)),
    ("missing link", lambda d: d["links"].pop("foot"), ("links", "foot")),
    ("missing field", lambda d: d.pop("thigh_length"), ("thigh_length",)),
]


@pytest.mark.parametrize(("mutate", "loc"), [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_model_rejected_with_loc(
    hrp2: RobotModel, mutate: Mutator, loc: tuple[str | int, ...]
) -> None:
    d = copy.deepcopy(robot_to_dict(hrp2))
    mutate(d)
    with pytest.raises(RobotModelError) as ei:
        robot_from_dict(d)
    assert ei.value.loc == loc
    assert str(ei.value).startswith(".".join(str(p) for p in loc) + ": ")


def test_bad_model_rejected_by_constructor(hrp2: RobotModel) -> None:
    # Validation runs in __post_init__, so dataclasses.replace cannot build a bad model either.
    with pytest.raises(RobotModelError) as ei:
        replace(hrp2, thigh_length=-1.0)
    assert ei.value.loc == ("thigh_length",)
    with pytest.raises(RobotModelError) as ei:
        replace(hrp2, knee_min=2.0)
    assert ei.value.loc == ("knee_min",)


def test_error_is_a_value_error() -> None:
    err = RobotModelError(("links", "foot", "mass"), "must be positive")
    assert isinstance(err, ValueError)
    assert str(err) == "links.foot.mass: must be positive"


# Input that robot_from_dict once let through (gaps found by these tests, since fixed):
# each must be refused with a precise loc.
GAPS: list[tuple[str, Mutator, tuple[str | int, ...]]] = [
    # float("abc") raises a bare ValueError inside robot_from_dict: no loc.
    ("string mass", _set(("links", "thigh", "mass"), "abc"), ("links", "thigh", "mass")),
    # float(True) == 1.0: the validator's bool check never sees the bool.
    ("bool mass", _set(("links", "thigh", "mass"), True), ("links", "thigh", "mass")),
    # p[0], p[1] are taken and the third coordinate is silently dropped.
    (
        "3-coordinate outline point",
        _set(("outlines", "thigh"), [[0.0, 0.0, 0.0], [0.0, -0.3, 0.0]]),
        ("outlines", "thigh", 0),
    ),
    # only consecutive repeats are checked.
    (
        "repeated non-consecutive point",
        _set(
            ("outlines", "foot"),
            [[-0.105, -0.105], [0.1356, -0.105], [-0.105, -0.105], [0.0, -0.07]],
        ),
        ("outlines", "foot"),
    ),
]


@pytest.mark.parametrize(("mutate", "loc"), [b[1:] for b in GAPS], ids=[b[0] for b in GAPS])
def test_known_validation_gaps(
    hrp2: RobotModel, mutate: Mutator, loc: tuple[str | int, ...]
) -> None:
    d = copy.deepcopy(robot_to_dict(hrp2))
    mutate(d)
    with pytest.raises(RobotModelError) as ei:
        robot_from_dict(d)
    assert ei.value.loc == loc


@pytest.mark.skipif(
    __import__("planner.robot.builtin", fromlist=["x"]).robots_extra_missing() is not None,
    reason="needs the robots extra",
)
def test_talos_is_reduced_once_into_the_disk_cache(tmp_path) -> None:
    """The first process reduces Talos' URDF with pinocchio and writes the model to the
    cache; the next reads it, without importing pinocchio (80 MB and a second per worker),
    and gets the same model, notes included. A corrupt entry is reduced again."""
    import json
    import os
    import subprocess
    import sys

    code = (
        "import json, sys\n"
        "from planner.robot.builtin import talos\n"
        "from planner.robot.model import robot_to_dict\n"
        "m = talos()\n"
        "print(json.dumps({'pin': 'pinocchio' in sys.modules, 'robot': robot_to_dict(m)}))\n"
    )
    env = {**os.environ, "STEPOVER_CACHE_DIR": str(tmp_path)}

    def run() -> dict:
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        return json.loads(out.stdout)

    first, second = run(), run()
    assert first["pin"] and not second["pin"]
    assert first["robot"] == second["robot"]
    (entry,) = tmp_path.glob("talos-*[0-9a-f].json")
    entry.write_text(entry.read_text()[:100])
    third = run()
    assert third["pin"] and third["robot"] == first["robot"]
