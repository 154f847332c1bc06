"""A robot's numbers in the frontal plane (issue 27 item 1 groundwork; the contract's
"The frontal plane" names them: ``hip_width``, ``step_width``, ``foot.inner``,
``foot.outer``, and the hip yaw, hip roll and ankle roll joints' ranges, speed and torque
limits), held by :class:`planner.robot.model.RobotModel` as ``frontal``.

HRP-2's, from the public ``hrp2_14`` URDF (joint origins and ``<limit>``) and jrl-walkgen's
step-over planner and HRP-2 data:

- hip joint centres at y = ±0.060 m (``LLEG_JOINT0`` origin); the shank's 0.035 m lateral
  offset at the ankle (``LLEG_JOINT4`` origin y = +0.035) puts straight legs' ankles at
  ±0.095 m; reduced to the contract's plane-per-leg form, the offset is the leg plane's
  tilt of a straight leg, atan(0.035 / 0.6) = 3.3° (the hips stay at ±0.060 m);
- step width 0.19 m (the step-over planner's; normal walking tests use 0.21 m);
- sole 0.2172 × 0.138 m; the ankle's lateral place in the sole is not public: centred, a
  STAND-IN;
- the left leg's ranges (the right leg mirrored: [−high, −low]), speeds and efforts:
  hip yaw (``LLEG_JOINT0``) −30…+45°, 3.54108 rad/s, 86.2 N m; hip roll (``LLEG_JOINT1``)
  −20…+35°, 3.80952 rad/s, 175.4 N m; ankle roll (``LLEG_JOINT5``) −35…+20°,
  9.14286 rad/s, 73.1 N m. A positive roll about +x moves the hanging foot toward +y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

ROLL_JOINTS = ("hip_yaw", "hip_roll", "ankle_roll")


@dataclass(frozen=True)
class RollJoint:
    """One of the hip yaw, hip roll, ankle roll joints, as the left leg reads it."""

    low: float  # rad
    high: float  # rad
    speed: float | None = None  # rad/s; None: the robot gives none
    torque: float | None = None  # N m; None: the robot gives none

    def range(self, side: str) -> tuple[float, float]:
        """The range of this joint on ``side`` ("left" or "right"; rad): the right leg's
        is mirrored."""
        return (self.low, self.high) if side == "left" else (-self.high, -self.low)


@dataclass(frozen=True)
class Frontal:
    """A robot's lateral geometry and its yaw and roll joints."""

    hip_width: float  # m, between the two hip joint centres
    step_width: float  # m, between the ankles while walking
    inner: float  # m, ankle to the sole's inner edge
    outer: float  # m, ankle to the sole's outer edge
    # each as the left leg reads it (the right leg's range mirrored)
    hip_yaw: RollJoint
    hip_roll: RollJoint
    ankle_roll: RollJoint

    @property
    def joints(self) -> dict[str, RollJoint]:
        """ROLL_JOINTS by name."""
        return {n: getattr(self, n) for n in ROLL_JOINTS}

    def foot_y(self, side: str) -> float:
        """The ankle's lateral place walking straight (m): left +, right −."""
        return (0.5 if side == "left" else -0.5) * self.step_width

    def hip_y(self, side: str) -> float:
        """The hip joint's lateral place from the pelvis centre (m): left +, right −."""
        return (0.5 if side == "left" else -0.5) * self.hip_width


def hrp2_frontal() -> Frontal:
    """HRP-2's (the module docstring)."""
    deg = math.radians
    return Frontal(
        hip_width=0.12,
        step_width=0.19,
        inner=0.069,
        outer=0.069,
        hip_yaw=RollJoint(deg(-30.0), deg(45.0), 3.54108, 86.2),
        hip_roll=RollJoint(deg(-20.0), deg(35.0), 3.80952, 175.4),
        ankle_roll=RollJoint(deg(-35.0), deg(20.0), 9.14286, 73.1),
    )
