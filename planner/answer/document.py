"""Pydantic models of the documents the planner answers with (the contract's plan document).

These models describe the shape, meaning and unit of every field for readers of the API docs
(OpenAPI/Swagger/ReDoc) and for clients that want typed access. They are *not* used to build
or validate responses on the hot path: a plan carries tens of thousands of numbers, which are
encoded straight from numpy arrays with orjson. Every model allows extra fields, as the
contract does ("you may add fields").

Units are SI (metres, seconds, radians); the frame is the contract's: ``x`` forward, ``y`` to
the robot's left, ``z`` up, origin on the floor midway between the ankles of the initial
stance. A plan in 3-D (``plane``: "3d", the default) has every ``y`` field; a sagittal-only
plan (``plane``: "sagittal", asked for) has none and is not executable by a real robot as
it stands.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from planner.answer.schemas import RobotModelIn

_OPEN = ConfigDict(extra="allow")

Series = list[float]
"""One value per sample of ``trajectory.t``."""


def _f(desc: str, **kw: Any) -> Any:
    return Field(description=desc, **kw)


class XZ(BaseModel):
    """A point's path, one value per sample: x and z, and y in a plan in 3-D."""

    model_config = _OPEN
    x: Series = _f("forward coordinate per sample, m")
    y: Series | None = _f(
        "lateral coordinate per sample (to the robot's left), m; a plan in 3-D only",
        default=None,
    )
    z: Series = _f("height above the floor per sample, m")


class LegTrajectory(BaseModel):
    """One leg's joint positions, foot attitude and contact state per sample."""

    model_config = _OPEN
    knee: XZ = _f("knee joint position (in 3-D: in the leg's tilted plane), m")
    ankle: XZ = _f("ankle joint position, m")
    foot_pitch: Series = _f("absolute foot angle (positive lifts the toe) per sample, rad")
    support: list[bool] = _f("true while this foot bears weight, per sample")


class Joints(BaseModel):
    """Joint angles as the robot reads them: the pitch joints (``left_hip``, ``left_knee``,
    ``left_ankle``: rotations about +y, y to the robot's left) and, in a plan in 3-D, hip
    yaw (about z), hip roll and ankle roll (about +x: a positive roll moves the hanging foot
    toward +y): each leg the chain pelvis → hip yaw → hip roll → hip pitch → knee → ankle
    pitch → ankle roll → sole, each axis the pelvis frame's turned by the joints before
    it; the exact inverse kinematics of ``knee`` and ``ankle`` (forward kinematics gives
    them back to 1e-6 m)."""

    model_config = _OPEN
    left_hip: Series = _f("left hip pitch = φ_trunk − φ_thigh per sample, rad")
    left_knee: Series = _f("left knee = φ_thigh − φ_shank per sample, rad")
    left_ankle: Series = _f("left ankle pitch = φ_shank − φ_foot per sample, rad")
    right_hip: Series = _f("right hip pitch = φ_trunk − φ_thigh per sample, rad")
    right_knee: Series = _f("right knee = φ_thigh − φ_shank per sample, rad")
    right_ankle: Series = _f("right ankle pitch = φ_shank − φ_foot per sample, rad")
    left_hip_yaw: Series | None = _f(
        "left hip yaw angle per sample, rad (a plan in 3-D)", default=None
    )
    left_hip_roll: Series | None = _f(
        "left hip roll angle per sample, rad (a plan in 3-D)", default=None
    )
    left_ankle_roll: Series | None = _f(
        "left ankle roll angle per sample, rad (a plan in 3-D)", default=None
    )
    right_hip_yaw: Series | None = _f(
        "right hip yaw angle per sample, rad (a plan in 3-D)", default=None
    )
    right_hip_roll: Series | None = _f(
        "right hip roll angle per sample, rad (a plan in 3-D)", default=None
    )
    right_ankle_roll: Series | None = _f(
        "right ankle roll angle per sample, rad (a plan in 3-D)", default=None
    )


class JointVelocities(BaseModel):
    """d/dt of ``joints`` by central differences (one-sided at the first and last sample)."""

    model_config = _OPEN
    left_hip: Series = _f("left hip pitch speed per sample, rad/s")
    left_knee: Series = _f("left knee speed per sample, rad/s")
    left_ankle: Series = _f("left ankle pitch speed per sample, rad/s")
    right_hip: Series = _f("right hip pitch speed per sample, rad/s")
    right_knee: Series = _f("right knee speed per sample, rad/s")
    right_ankle: Series = _f("right ankle pitch speed per sample, rad/s")
    left_hip_yaw: Series | None = _f(
        "left hip yaw speed per sample, rad/s (a plan in 3-D)", default=None
    )
    left_hip_roll: Series | None = _f(
        "left hip roll speed per sample, rad/s (a plan in 3-D)", default=None
    )
    left_ankle_roll: Series | None = _f(
        "left ankle roll speed per sample, rad/s (a plan in 3-D)", default=None
    )
    right_hip_yaw: Series | None = _f(
        "right hip yaw speed per sample, rad/s (a plan in 3-D)", default=None
    )
    right_hip_roll: Series | None = _f(
        "right hip roll speed per sample, rad/s (a plan in 3-D)", default=None
    )
    right_ankle_roll: Series | None = _f(
        "right ankle roll speed per sample, rad/s (a plan in 3-D)", default=None
    )


class JointAccelerations(BaseModel):
    """d²/dt² of ``joints`` by second differences (q[k+1] − 2 q[k] + q[k−1]) / T², the ones
    the multibody ZMP is computed with (second-order one-sided at the ends)."""

    model_config = _OPEN
    left_hip: Series = _f("left hip pitch acceleration per sample, rad/s²")
    left_knee: Series = _f("left knee acceleration per sample, rad/s²")
    left_ankle: Series = _f("left ankle pitch acceleration per sample, rad/s²")
    right_hip: Series = _f("right hip pitch acceleration per sample, rad/s²")
    right_knee: Series = _f("right knee acceleration per sample, rad/s²")
    right_ankle: Series = _f("right ankle pitch acceleration per sample, rad/s²")
    left_hip_yaw: Series | None = _f(
        "left hip yaw acceleration per sample, rad/s² (a plan in 3-D)", default=None
    )
    left_hip_roll: Series | None = _f(
        "left hip roll acceleration per sample, rad/s² (a plan in 3-D)", default=None
    )
    left_ankle_roll: Series | None = _f(
        "left ankle roll acceleration per sample, rad/s² (a plan in 3-D)", default=None
    )
    right_hip_yaw: Series | None = _f(
        "right hip yaw acceleration per sample, rad/s² (a plan in 3-D)", default=None
    )
    right_hip_roll: Series | None = _f(
        "right hip roll acceleration per sample, rad/s² (a plan in 3-D)", default=None
    )
    right_ankle_roll: Series | None = _f(
        "right ankle roll acceleration per sample, rad/s² (a plan in 3-D)", default=None
    )


class JointTorques(BaseModel):
    """Joint torques by the inverse dynamics of the 7-link model (planner.robot.dynamics): the
    torque on the distal link, positive where it increases the joint angle (the robot's
    pitch convention, as ``joints``); the ground reaction acts at the ZMP, split between
    the feet in double support by the ZMP's position between the ankles. In a plan in 3-D
    every joint's, by the inverse dynamics of the 3-D legs (planner.robot.dynamics3d), the
    ground reaction at the ZMP (x, y) split the same way (its projection on the line
    between the ankles), each leg's torque the moment on its distal part about the
    joint's axis."""

    model_config = _OPEN
    left_hip: Series = _f("left hip pitch torque per sample, N m")
    left_knee: Series = _f("left knee torque per sample, N m")
    left_ankle: Series = _f("left ankle pitch torque per sample, N m")
    right_hip: Series = _f("right hip pitch torque per sample, N m")
    right_knee: Series = _f("right knee torque per sample, N m")
    right_ankle: Series = _f("right ankle pitch torque per sample, N m")
    left_hip_yaw: Series | None = _f(
        "left hip yaw torque per sample, N m (a plan in 3-D)", default=None
    )
    left_hip_roll: Series | None = _f(
        "left hip roll torque per sample, N m (a plan in 3-D)", default=None
    )
    left_ankle_roll: Series | None = _f(
        "left ankle roll torque per sample, N m (a plan in 3-D)", default=None
    )
    right_hip_yaw: Series | None = _f(
        "right hip yaw torque per sample, N m (a plan in 3-D)", default=None
    )
    right_hip_roll: Series | None = _f(
        "right hip roll torque per sample, N m (a plan in 3-D)", default=None
    )
    right_ankle_roll: Series | None = _f(
        "right ankle roll torque per sample, N m (a plan in 3-D)", default=None
    )


class Trajectory(BaseModel):
    """The whole motion sampled uniformly at ``sample_time``; every array has len(t) values.

    Positions and angles (hip, trunk, knees, ankles, feet, joints) carry 9 decimals (nm,
    nrad): the multibody ZMP recomputed from them by second differences reproduces ``zmp``
    to a few µm. Other values carry 6."""

    model_config = _OPEN
    t: Series = _f("sample times from the start of the motion, s")
    zmp_ref: Series = _f("reference ZMP x given to the preview controller, m")
    zmp_first_loop: Series = _f("multibody ZMP x of the motion after the first preview loop, m")
    zmp: Series = _f("multibody ZMP x of the final motion, m")
    zmp_ref_y: Series | None = _f(
        "reference ZMP y: under the stance sole in single support, moving between the soles "
        "in double support, m (a plan in 3-D)",
        default=None,
    )
    zmp_first_loop_y: Series | None = _f(
        "lateral multibody ZMP of the 3-D motion after the first preview loop, m", default=None
    )
    zmp_y: Series | None = _f("lateral multibody ZMP of the final 3-D motion, m", default=None)
    cog: XZ = _f("multibody centre of gravity of the final motion, m")
    hip: XZ = _f(
        "the pelvis centre (midway between the two hip joints; the hip joint in the "
        "sagittal plane), m"
    )
    trunk_pitch: Series = _f("absolute trunk angle (positive leans backwards), rad")
    left: LegTrajectory = _f("left leg")
    right: LegTrajectory = _f("right leg")
    joints: Joints = _f("joint angles, rad")
    joint_velocities: JointVelocities = _f("joint speeds, same keys as joints, rad/s")
    joint_accelerations: JointAccelerations = _f("joint accelerations, same keys as joints, rad/s²")
    joint_torques: JointTorques = _f("joint torques, same keys as joints, N m")


class StepOver(BaseModel):
    """The double-support configuration straddling the obstacle."""

    model_config = _OPEN
    first_leg: Literal["left", "right"] = _f("the leg that crosses first")
    step_length: float = _f("rear ankle to front ankle while straddling the obstacle, m")
    hip_height: float = _f("hip height while straddling the obstacle, m")
    rear_ankle_x: float = _f("x of the rear ankle (before the obstacle), m")
    front_ankle_x: float = _f("x of the front ankle (after the obstacle), m")
    hip_x_double_support: float | None = _f("hip x in the straddle, m", default=None)
    delta_ds: float | None = _f(
        "admissible hip x range in the straddle (Δ_ds of the paper), m", default=None
    )
    hip_tolerance: float | None = _f(
        "the hip x uncertainty the straddle was sized for, m: the request's "
        "gait.hip_tolerance, or 0 for a short straddle (planned for the exact hip where the "
        "second stage checks every sample; the request echo keeps the caller's value)",
        default=None,
    )
    knee_min: float | None = _f(
        "the knee bend the straddle keeps (q_min of §IV.A: 45 deg, else 25 deg), rad",
        default=None,
    )
    over_single: float | None = _f(
        "the single support of the step before, both crossing steps and the step after, s: "
        "the request's gait.step_times.over_single, or, where the request left it unset "
        "and no straddle at the default gave an executable plan, the planner's faster one "
        "(the request echo keeps the caller's value)",
        default=None,
    )


class Foothold(BaseModel):
    """Where a foot is placed, and when it leaves and reaches that place."""

    model_config = _OPEN
    foot: Literal["left", "right"] = _f("which foot")
    x: float = _f("ankle x of the foothold, m")
    y: float | None = _f("ankle y of the foothold (a plan in 3-D), m", default=None)
    lift_off: float | None = _f("time the foot leaves its previous foothold, s")
    touch_down: float | None = _f("time the foot lands on this foothold, s")
    kind: str | None = _f(
        "role of the step: approach, before (the step before the obstacle), first_over and "
        "second_over (the crossing steps), after, closing",
        default=None,
    )


class Diagnostics(BaseModel):
    """Margins and checks of the final motion, and where the time went."""

    model_config = _OPEN
    min_clearance: float = _f(
        "smallest distance between any leg link outline and the obstacle itself, m"
    )
    min_zmp_margin: float = _f(
        "smallest signed distance of the ZMP inside the support region (negative: outside), "
        "m: in 3-D of (zmp, zmp_y) inside the support polygon (the stance sole's rectangle, "
        "both soles' convex hull in double support); in the sagittal plane of zmp in x"
    )
    min_zmp_margin_x: float | None = _f(
        "in 3-D: the sagittal margin alone (zmp inside the soles' x extent), m", default=None
    )
    max_zmp_error_y: float | None = _f(
        "largest |zmp_y − zmp_ref_y| (the first and last 6 samples, whose second "
        "differences are one-sided, left out), m",
        default=None,
    )
    lateral: dict[str, float] | None = _f(
        "the 3-D motion: cog_sway and hip_sway (largest |y|), min_knee_angle_3d (rad), "
        "min_leg_gap_y (the smallest lateral distance between the legs' knees or ankles), "
        "max_overreach (m, 0: every ankle reached) and min_clearance_3d (the 3-D legs' "
        "smallest distance to the obstacle, their x-z outlines with the 3-D knees), m",
        default=None,
    )
    joint_peaks_3d: dict[str, dict[str, Any]] | None = _f(
        "per joint of the 3-D legs (left_hip_yaw ... right_ankle_roll, the pitch joints' 3-D "
        "values): range_excess (rad), peak speed and |torque| with their times, limits and "
        "ratios (at most 1 in every plan with limits=enforce)",
        default=None,
    )
    plane: Literal["3d", "sagittal"] | None = _f(
        "which plane the checks covered (as the document's plane)", default=None
    )
    max_zmp_error_first_loop: float = _f("largest |zmp_first_loop − zmp_ref|, m")
    max_zmp_error: float = _f("largest |zmp − zmp_ref| of the final motion, m")
    min_knee_angle: float = _f("smallest knee flexion over the motion, rad")
    hip_height_raised: bool = _f("true if the hip was raised above nominal to clear the obstacle")
    adapter_corrections: int = _f("samples the trajectory adapter had to correct (count)")
    joint_limit_excess: dict[str, float] = _f(
        "largest excursion past each joint's range (hip, knee, ankle), rad: 0 in every plan "
        "unless the request asks for limits=report (then only knee and ankle are kept)"
    )
    max_joint_speed: dict[str, float] = _f(
        "largest speed of each joint kind over both legs (hip, knee, ankle), rad/s"
    )
    max_joint_torque: dict[str, float] | None = _f(
        "largest |torque| of each joint kind over both legs (hip, knee, ankle), N m",
        default=None,
    )
    joint_peaks: dict[str, dict[str, Any]] | None = _f(
        "per joint (left_hip ... right_ankle): peak speed (rad/s) and |torque| (N m), the time "
        "of each (speed_at, torque_at, s), the robot's limits (null where the model gives "
        "none) and the ratios peak / limit (at most 1 in every plan with limits=enforce)",
        default=None,
    )
    limits: dict[str, Any] | None = _f(
        "which limits the plan keeps: mode (enforce or report), enforced, not_given (limits "
        "the robot model does not give, so they could not be checked) and a note",
        default=None,
    )
    swing_sole_apex: dict[str, float] | None = _f(
        "per leg, the highest point its sole reaches above the safety boundary's top while it "
        "swings over the obstacle, m",
        default=None,
    )
    swing_overshoot: dict[str, dict[str, float]] | None = _f(
        "per leg, over its swing across the obstacle: how far the ankle goes behind its "
        "lift-off (behind) and ahead of its landing (ahead), m; room the motion sweeps along "
        "the path besides the obstacle's",
        default=None,
    )
    stage: Literal["analytic", "optimised"] | None = _f(
        "which stage gave the motion: the paper's chain alone (analytic) or the "
        "executable-motion optimisation after it (optimised, see second_stage)",
        default=None,
    )
    max_joint_acceleration: dict[str, float] = _f(
        "largest acceleration of each joint over both legs (hip, knee, ankle), rad/s²"
    )
    timings_ms: dict[str, float] = _f(
        "wall-clock time per planning stage, ms, with the second stage's and the refinement's "
        "solve and build times (second_stage_solve, refine_build, ...). With the solve_time and "
        "build_time fields, the only part of a plan that varies between identical requests; "
        "empty when the request asked for ?timings=false"
    )


class Refinement(BaseModel):
    """Outcome of the refinement a request asked for: the second stage's problem run once
    more on the returned plan, until its cost settles (planner.optimisation.refine)."""

    model_config = _OPEN
    status: Literal["not_requested", "solved", "max_time", "infeasible", "failed"] = _f(
        "not_requested; solved (the plan is the refined one); max_time (out of time: the plan "
        "as it was); infeasible or failed (no refined motion that passes every check)"
    )
    iterations: int | None = _f("Ipopt iterations over every solve (count)", default=None)
    rounds: int | None = _f("solves (separating lines re-chosen between them)", default=None)
    solve_time: float | None = _f(
        "Ipopt wall time over every solve, s (wall clock: left out with ?timings=false)",
        default=None,
    )
    build_time: float | None = _f(
        "solver build time, 0 when already built, s (wall clock: left out with ?timings=false)",
        default=None,
    )
    returned: Literal["refined plan", "the plan as it was"] | None = _f(
        "which plan the document holds", default=None
    )
    reason: str | None = _f("why the plan was not refined", default=None)


class SecondStage(BaseModel):
    """The executable-motion optimisation (planner.optimisation) after the paper's chain."""

    model_config = _OPEN
    status: Literal[
        "not_needed", "solved", "max_iter", "max_time", "stalled", "infeasible", "failed"
    ] = _f(
        "not_needed (the chain's plan kept every limit), or the Ipopt outcome (stalled: stopped "
        "far from its rows, which it no longer approached)"
    )
    iterations: int | None = _f("Ipopt iterations over every solve (count)", default=None)
    solve_time: float | None = _f(
        "Ipopt wall time over every solve, s (wall clock: left out with ?timings=false)",
        default=None,
    )
    build_time: float | None = _f(
        "solver build time, 0 when already built, s (wall clock: left out with ?timings=false)",
        default=None,
    )
    rounds: int | None = _f("solves (separating lines re-chosen between them)", default=None)
    kinematic_first: bool | None = _f(
        "the first solve left out the ZMP and torque rows (the chain's motion overstretched a leg)",
        default=None,
    )
    chain_refusal: str | None = _f("what the chain's own plan broke", default=None)
    warm_start: Literal["chain", "low", "atlas"] | None = _f(
        "where the optimisation started: the chain's motion, plain low swings over the "
        "boundary (the chain found no P1/P2, or its motion led nowhere), or the robot's "
        "atlas of solved problems (the corners of its cell in atlas_corners)",
        default=None,
    )
    atlas_corners: list[list[float]] | None = _f(
        "warm_start atlas: the atlas nodes blended into the start, each [boundary height m, "
        "boundary width m, weight]",
        default=None,
    )
    fallback: bool | None = _f(
        "the motion returned is an earlier round's (the last solve's motion failed a check)",
        default=None,
    )


class RobotDocument(RobotModelIn):
    """The full robot model used (the contract's robot model); lengths in m, masses in kg."""

    model_config = ConfigDict(extra="allow", strict=True)


class PlanDocument(BaseModel):
    """The plan: footholds, the sampled whole-body motion and its diagnostics."""

    model_config = _OPEN
    feasible: bool = _f("always true for a plan (an infeasible obstacle is a 422 problem)")
    robot: RobotDocument = _f("the full robot model used")
    request: dict[str, Any] = _f(
        "the request with every default filled in (the PlanRequest shape; units as there)"
    )
    step_over: StepOver = _f("the straddle configuration")
    plane: Literal["3d", "sagittal"] = _f(
        "3d: the plan has its lateral motion and keeps the ZMP inside the soles in x and y "
        "(what a robot performs); sagittal: asked for by the request, the sagittal plane "
        "alone, not executable by a real robot as it stands",
        default="3d",
    )
    footholds: list[Foothold] = _f("every foothold in time order")
    trajectory: Trajectory = _f("the sampled motion")
    diagnostics: Diagnostics = _f("margins and timings")
    second_stage: SecondStage | None = _f(
        "the executable-motion optimisation's outcome", default=None
    )
    refinement: Refinement = _f("the optional optimisation's outcome")


class FeasibilityDocument(BaseModel):
    """Whether the obstacle can be stepped over, and the straddle configuration if so.

    When ``feasible`` is false only ``reason`` is guaranteed; the configuration fields may be
    absent or null."""

    model_config = _OPEN
    feasible: bool = _f("true if a double-support straddle over the obstacle exists")
    reason: str | None = _f("why not, in words a person can act on (null when feasible)")
    step_length: float | None = _f("rear ankle to front ankle while straddling, m", default=None)
    hip_height: float | None = _f("hip height while straddling, m", default=None)
    rear_ankle_x: float | None = _f("x of the rear ankle, m", default=None)
    front_ankle_x: float | None = _f("x of the front ankle, m", default=None)
    hip_x_double_support: float | None = _f("hip x in the straddle, m", default=None)
    delta_ds: float | None = _f(
        "admissible hip x range in the straddle (Δ_ds of the paper), m", default=None
    )
    timings_ms: dict[str, float] | None = _f("wall-clock time of the check, ms", default=None)


class ErrorItem(BaseModel):
    """One invalid input."""

    model_config = _OPEN
    loc: list[str | int] = _f("path to the offending field (object keys and list indices)")
    msg: str = _f("what is wrong with it")


class ProblemDocument(BaseModel):
    """An error (RFC 9457 problem details, media type application/problem+json)."""

    model_config = _OPEN
    type: str = _f("URI identifying the problem kind; ends with a stable slug")
    title: str = _f("short summary of the problem kind")
    status: int = _f("the HTTP status code")
    detail: str = _f("what went wrong with this request")
    errors: list[ErrorItem] | None = _f("for validation errors: every invalid input", default=None)
    reason: str | None = _f(
        "for obstacle-infeasible: why the obstacle cannot be stepped over", default=None
    )


__all__ = [
    "Diagnostics",
    "ErrorItem",
    "FeasibilityDocument",
    "Foothold",
    "JointAccelerations",
    "JointVelocities",
    "Joints",
    "LegTrajectory",
    "PlanDocument",
    "ProblemDocument",
    "Refinement",
    "RobotDocument",
    "StepOver",
    "Trajectory",
]
