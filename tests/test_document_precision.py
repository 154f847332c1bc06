"""The plan document's samples are precise enough to recompute from (issue 11).

An integrator recomputes the multibody ZMP from the published positions by second
differences (as planner.robot.multibody does), and needs joint velocities and accelerations for a
torque controller. Positions rounded to 1 µm made that ZMP wrong by up to 13 mm (rounding
noise amplified by 4/T²); with 9 decimals it reproduces the published ``zmp`` to well under
0.1 mm. Everything is read back from the JSON bytes a client receives.
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

import planner
from planner.answer.schemas import RobotModelIn, resolve_robot
from planner.robot.kinematics import LegJoints, Pose, angles_from_joints
from planner.robot.multibody import multibody

SIDES = ("left", "right")
JOINTS = [f"{s}_{j}" for s in SIDES for j in ("hip", "knee", "ankle")]


@pytest.fixture(scope="module")
def published(paper_plan) -> dict:
    """The paper plan as a client reads it: the JSON bytes, decoded."""
    return json.loads(planner.dumps(paper_plan.document()))


def a(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


def zmp_from_positions(doc: dict) -> np.ndarray:
    """The multibody ZMP from the document alone: its robot model, sample time, hip,
    trunk and joint angles (link angles from the joints' definitions in Joints)."""
    tr = doc["trajectory"]
    robot = resolve_robot(RobotModelIn.model_validate(doc["robot"]))
    trunk = a(tr["trunk_pitch"])
    legs = {
        s: angles_from_joints(
            trunk, LegJoints(*(a(tr["joints"][f"{s}_{j}"]) for j in ("hip", "knee", "ankle")))
        )
        for s in SIDES
    }
    pose = Pose(a(tr["hip"]["x"]), a(tr["hip"]["z"]), trunk, legs["left"], legs["right"])
    return multibody(robot, pose, doc["request"]["sample_time"]).zmp


def rounded(doc: dict, decimals: int) -> dict:
    out = copy.deepcopy(doc)
    tr = out["trajectory"]
    tr["trunk_pitch"] = np.round(tr["trunk_pitch"], decimals).tolist()
    tr["hip"] = {k: np.round(v, decimals).tolist() for k, v in tr["hip"].items()}
    tr["joints"] = {k: np.round(v, decimals).tolist() for k, v in tr["joints"].items()}
    return out


def test_the_zmp_is_reproduced_from_the_published_positions(published) -> None:
    err = np.abs(zmp_from_positions(published) - a(published["trajectory"]["zmp"]))
    assert err.max() < 1e-4  # the bar: 0.1 mm
    assert err.max() < 2e-5  # measured 6.6 µm on the paper's case


def test_micrometre_positions_could_not_reproduce_it(published) -> None:
    # the test above can fail: with the old 6 decimals the recomputed ZMP is off by mm
    err = np.abs(zmp_from_positions(rounded(published, 6)) - a(published["trajectory"]["zmp"]))
    assert err.max() > 1e-3


def test_joint_velocities_and_accelerations_are_published(published) -> None:
    tr = published["trajectory"]
    T = published["request"]["sample_time"]
    n = len(tr["t"])
    assert set(tr["joint_velocities"]) == set(JOINTS) == set(tr["joint_accelerations"])
    for j in JOINTS:
        q, v, acc = (
            a(tr["joints"][j]),
            a(tr["joint_velocities"][j]),
            a(tr["joint_accelerations"][j]),
        )
        assert v.shape == acc.shape == (n,)
        # central differences of the published angles (independent of the planner's code)
        np.testing.assert_allclose(v[1:-1], (q[2:] - q[:-2]) / (2 * T), atol=2e-6)
        np.testing.assert_allclose(acc[1:-1], (q[2:] - 2 * q[1:-1] + q[:-2]) / T**2, atol=1e-4)
        # the robot stands (nearly) still at both ends
        assert abs(v[0]) < 1e-3 and abs(v[-1]) < 1e-3
        assert abs(acc[0]) < 0.1 and abs(acc[-1]) < 0.1
    # the diagnostics' largest speed and acceleration per joint are these series' maxima
    d = published["diagnostics"]
    for name in ("hip", "knee", "ankle"):
        vmax = max(np.abs(a(tr["joint_velocities"][f"{s}_{name}"])).max() for s in SIDES)
        amax = max(np.abs(a(tr["joint_accelerations"][f"{s}_{name}"])).max() for s in SIDES)
        assert vmax == pytest.approx(d["max_joint_speed"][name], abs=1e-4)
        assert amax == pytest.approx(d["max_joint_acceleration"][name], abs=1e-3)
        assert vmax > 0.1 and amax > 1.0  # the legs do move


def test_the_document_model_describes_the_new_series() -> None:
    from planner.answer.document import Trajectory

    fields = Trajectory.model_fields
    assert "rad/s" in (fields["joint_velocities"].description or "")
    assert "rad/s²" in (fields["joint_accelerations"].description or "")
