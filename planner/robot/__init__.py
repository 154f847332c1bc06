"""The robot model: what the method knows of the robot, and the physics it computes with.

Modules: :mod:`~planner.robot.model` (the planar model, its validation, HRP-2's numbers),
:mod:`~planner.robot.urdf` and :mod:`~planner.robot.outline` (a URDF reduced to that model),
:mod:`~planner.robot.builtin` (the built-in robots), :mod:`~planner.robot.kinematics`
(forward and inverse kinematics on floats, arrays and CasADi symbols alike),
:mod:`~planner.robot.multibody` (the 7-link multibody ZMP, §III),
:mod:`~planner.robot.dynamics` (inverse dynamics: the joint torques),
:mod:`~planner.robot.limits` (soles, reach), :mod:`~planner.robot.collision` (the legs'
segments l1..l7 and the oriented-area test against the safety boundary, §IV.A).

``planner.robot.RobotModel`` and ``planner.robot.RobotModelError`` stay importable from
here, as before the model moved to :mod:`planner.robot.model`.
"""

from planner.robot.model import RobotModel, RobotModelError

__all__ = ["RobotModel", "RobotModelError"]
