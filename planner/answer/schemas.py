"""Pydantic models of the boundary: the request and the plan document of the contract.

The CLI and the HTTP service share these. Numbers are strict (``true`` is not 1.0) and
finite (NaN/Infinity rejected); unknown fields are rejected. ``to_problem`` is the one
place where a request becomes the core's frozen dataclasses.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, field_validator

from planner.problem import (
    CROSSING_TIMES,
    GaitOptions,
    Margin,
    Obstacle,
    Problem,
    RefineOptions,
    StepTimes,
)
from planner.robot.builtin import builtin_names, get_builtin
from planner.robot.model import LATERAL_FIELDS, RobotModel, RobotModelError, robot_from_dict

_STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


def _m(desc: str, **kw: Any) -> Any:
    return Field(description=desc, **kw)


class ObstacleIn(BaseModel):
    model_config = _STRICT
    height: float = _m("O_h: obstacle height, m", gt=0.0, le=2.0)
    width: float = _m("O_w: extent along the walking direction, m", gt=0.0, le=2.0)
    distance: float = _m("from x = 0 to the obstacle's near face, m", ge=0.0, le=50.0)


class SafetyMarginIn(BaseModel):
    model_config = _STRICT
    horizontal: float = _m("S_w: added on both vertical faces, m", default=0.03, ge=0.0, le=0.5)
    vertical: float = _m("S_h: added on top, m", default=0.03, ge=0.0, le=0.5)


class RefineIn(BaseModel):
    model_config = _STRICT
    enabled: bool = _m(
        "run the second stage's optimisation once more on the returned plan, until its cost "
        "settles (lower, smoother swings)",
        default=False,
    )
    max_wall_time: float = _m(
        "the refinement's solves end within this, s (the plan comes back as it was if they "
        "do not finish)",
        default=5.0,
        gt=0.0,
        le=60.0,
    )


_t = StepTimes()
_crossing = " or ".join(f"{t:g}" for t in CROSSING_TIMES)


class StepTimesIn(BaseModel):
    model_config = _STRICT
    normal_single: float = _m(
        "single support of a normal step, s", default=_t.normal_single, ge=0.3, le=5.0
    )
    normal_double: float = _m(
        "double support of a normal step, s", default=_t.normal_double, ge=0.005, le=2.0
    )
    over_single: float = _m(
        "single support of the step before, both crossing steps and the step after, s. "
        f"Left unset, the planner may use a faster crossing ({_crossing} s) where no straddle "
        "at the default gives an executable plan (the plan's step_over.over_single says which)",
        default=_t.over_single,
        ge=0.5,
        le=5.0,
    )
    over_double: float = _m(
        "double supports of the step-over steps (the straddle), s",
        default=_t.over_double,
        ge=0.005,
        le=2.0,
    )
    start: float = _m("standing still before the first step, s", default=_t.start, ge=0.2, le=10.0)
    end: float = _m("standing still after the last step, s", default=_t.end, ge=0.5, le=10.0)


_g = GaitOptions()


class GaitIn(BaseModel):
    model_config = _STRICT
    nominal_step: float = _m(
        "longest approach step (foothold to foothold), m", default=_g.nominal_step, ge=0.05, le=0.4
    )
    swing_height: float = _m(
        "apex of a normal swing foot above the floor, m", default=_g.swing_height, ge=0.01, le=0.2
    )
    apex_clearance: float = _m(
        "leading-foot sole apex above the safety boundary, m",
        default=_g.apex_clearance,
        ge=0.0,
        le=0.2,
    )
    hip_tolerance: float = _m(
        "double-support hip x uncertainty the straddle must tolerate, m",
        default=_g.hip_tolerance,
        ge=0.0,
        le=0.1,
    )
    step_times: StepTimesIn = Field(default_factory=StepTimesIn)


Point = Annotated[list[float], Field(min_length=2, max_length=2)]


class LinkIn(BaseModel):
    model_config = _STRICT
    mass: float = _m("kg", gt=0.0, le=1000.0)
    com: Point = _m("CoM [x, z] in the link frame, m")
    inertia: float = _m("about the CoM, sagittal rotation, kg m²", ge=0.0, le=100.0)


class LinksIn(BaseModel):
    model_config = _STRICT
    trunk: LinkIn
    thigh: LinkIn
    shank: LinkIn
    foot: LinkIn


class FootIn(BaseModel):
    model_config = _STRICT
    heel: float = _m("ankle to heel, horizontal, m", gt=0.0, le=1.0)
    toe: float = _m("ankle to toe tip, horizontal, m", gt=0.0, le=1.0)
    inner: float | None = _m(
        "ankle to the sole's inner edge (toward the walking line), lateral, m",
        default=None,
        gt=0.0,
        le=1.0,
    )
    outer: float | None = _m(
        "ankle to the sole's outer edge, lateral, m", default=None, gt=0.0, le=1.0
    )


class OutlinesIn(BaseModel):
    model_config = _STRICT
    thigh: list[Point] = _m("thigh outline in its frame, m", min_length=2, max_length=64)
    shank: list[Point] = _m("shank outline l1..l7 in its frame, m", min_length=2, max_length=64)
    foot: list[Point] = _m("foot outline in its frame, m", min_length=2, max_length=64)


class JointLimitsIn(BaseModel):
    model_config = _STRICT
    hip: Point = _m("[low, high] hip pitch, rad")
    knee: Point = _m("[low, high] knee, rad")
    ankle: Point = _m("[low, high] ankle pitch, rad")
    hip_yaw: Point | None = _m("[low, high] hip yaw (about z), left leg, rad", default=None)
    hip_roll: Point | None = _m("[low, high] hip roll (about x), left leg, rad", default=None)
    ankle_roll: Point | None = _m("[low, high] ankle roll (about x), left leg, rad", default=None)


class JointCapsIn(BaseModel):
    model_config = _STRICT
    hip: float = _m("hip pitch", gt=0.0)
    knee: float = _m("knee", gt=0.0)
    ankle: float = _m("ankle pitch", gt=0.0)
    hip_yaw: float | None = _m("hip yaw", default=None, gt=0.0)
    hip_roll: float | None = _m("hip roll", default=None, gt=0.0)
    ankle_roll: float | None = _m("ankle roll", default=None, gt=0.0)


class RobotModelIn(BaseModel):
    """A full planar robot model (the contract's robot model)."""

    model_config = _STRICT
    name: str = _m("model name", min_length=1, max_length=64)
    thigh_length: float = _m("hip pitch axis to knee, m", gt=0.0, le=2.0)
    shank_length: float = _m("knee to ankle, m", gt=0.0, le=2.0)
    ankle_height: float = _m("ankle above the sole, m", gt=0.0, le=2.0)
    foot: FootIn
    hip_height_nominal: float = _m("walking hip height, m", gt=0.0, le=5.0)
    knee_min: float = _m("q_min: minimal knee flexion, rad", ge=0.0, le=1.5)
    links: LinksIn
    outlines: OutlinesIn
    joint_limits: JointLimitsIn | None = _m("pitch joint limits (default: HRP-2's)", default=None)
    speed_limits: JointCapsIn | None = _m(
        "joint speed limits, rad/s (none given: speeds are reported, not limited)", default=None
    )
    torque_limits: JointCapsIn | None = _m(
        "joint torque limits, N m (none given: torques are reported, not limited)", default=None
    )
    hip_width: float | None = _m(
        "between the two hip joint centres, m (with step_width, foot.inner/outer and the "
        "yaw and roll joints' ranges: the lateral fields a plan in 3-D needs)",
        default=None,
        gt=0.0,
        le=2.0,
    )
    step_width: float | None = _m(
        "between the ankles while walking, m", default=None, gt=0.0, le=2.0
    )
    notes: dict[str, str] | None = _m("sources and stand-in marks", default=None)


class UrdfLegIn(BaseModel):
    model_config = _STRICT
    hip: str = _m("the hip pitch joint's name in the URDF", min_length=1, max_length=200)
    knee: str = _m("the knee joint's name", min_length=1, max_length=200)
    ankle: str = _m("the ankle pitch joint's name", min_length=1, max_length=200)
    hip_yaw: str | None = _m(
        "the hip yaw joint's name (about the trunk's z; with hip_roll and ankle_roll, on "
        "both legs: the model's lateral fields come from the URDF)",
        default=None,
        min_length=1,
        max_length=200,
    )
    hip_roll: str | None = _m(
        "the hip roll joint's name (about the trunk's x)",
        default=None,
        min_length=1,
        max_length=200,
    )
    ankle_roll: str | None = _m(
        "the ankle roll joint's name (about the trunk's x)",
        default=None,
        min_length=1,
        max_length=200,
    )


class UrdfLegsIn(BaseModel):
    model_config = _STRICT
    left: UrdfLegIn
    right: UrdfLegIn


class PartialOutlinesIn(BaseModel):
    model_config = _STRICT
    thigh: list[Point] | None = _m("thigh outline, m (default: from collision)", default=None)
    shank: list[Point] | None = _m("shank outline, m (default: from collision)", default=None)
    foot: list[Point] | None = _m("foot outline, m (default: from collision)", default=None)


class UrdfRobotIn(BaseModel):
    """A robot given by its URDF: reduced by the planner to its planar 7-link model."""

    model_config = _STRICT
    urdf: str = _m(
        "the URDF's XML text (mesh collision shapes are ignored: a request never makes the "
        "service read files; give outlines for links that only have meshes)",
        min_length=1,
        max_length=16 * 1024 * 1024,
    )
    legs: UrdfLegsIn = _m("each leg's hip pitch, knee and ankle pitch joint names")
    trunk_link: str | None = _m(
        "the trunk's root link, whose frame gives forward (x) and up (z) (default: the "
        "URDF's root link)",
        default=None,
        max_length=200,
    )
    name: str | None = _m("model name (default: the URDF's)", default=None, max_length=64)
    reference_posture: dict[str, float] | None = _m(
        "joint values (rad, or m) of the other joints in the reference posture, in which "
        "arms, head and other joints are lumped into the trunk (default: all 0; the leg "
        "pitch joints are always 0, legs straight)",
        default=None,
    )
    knee_bend: float = _m(
        "knee angle of the nominal walking posture, rad (default: HRP-2's half-sitting)",
        default=0.8726646259971648,
        ge=0.0,
        le=2.0,
    )
    hip_height_nominal: float | None = _m(
        "walking hip height, m (default: from knee_bend)", default=None, gt=0.0, le=5.0
    )
    knee_min: float = _m(
        "q_min: minimal knee flexion, rad", default=0.2617993877991494, ge=0.0, le=1.5
    )
    foot: FootIn | None = _m(
        "heel and toe, and inner and outer (default: from the foot's collision; inner and "
        "outer only with the legs' yaw and roll joints named)",
        default=None,
    )
    ankle_height: float | None = _m(
        "ankle above the sole, m (default: from the foot's outline)", default=None, gt=0.0, le=2.0
    )
    outlines: PartialOutlinesIn | None = _m("outlines overriding the collision's", default=None)
    step_width: float | None = _m(
        "between the ankles while walking, m (default: the straight legs' ankle joints' "
        "distance; only with the legs' yaw and roll joints named)",
        default=None,
        gt=0.0,
        le=2.0,
    )


def _robot_kind(v: Any) -> str:
    if isinstance(v, str):
        return "name"
    if isinstance(v, dict) and ("urdf" in v or "legs" in v):
        return "urdf"
    if isinstance(v, UrdfRobotIn):
        return "urdf"
    return "model"


RobotIn = Annotated[
    Annotated[str, Tag("name")]
    | Annotated[RobotModelIn, Tag("model")]
    | Annotated[UrdfRobotIn, Tag("urdf")],
    Discriminator(_robot_kind),
]


class PlanRequest(BaseModel):
    """The request shared by ``POST /v1/plan``, ``stepover plan`` and ``planner.plan``."""

    model_config = _STRICT
    obstacle: ObstacleIn
    safety_margin: SafetyMarginIn = Field(default_factory=SafetyMarginIn)
    robot: RobotIn = _m(
        "a built-in model name, a full robot model, or a URDF with its leg joint names",
        default="hrp2",
    )
    first_leg: Literal["left", "right"] = _m("the leg that crosses first", default="right")
    sample_time: float = _m("output sample time, s", default=0.005, ge=0.002, le=0.02)
    gait: GaitIn = Field(default_factory=GaitIn)
    refine: RefineIn = Field(default_factory=RefineIn)
    limits: Literal["enforce", "report"] = _m(
        "enforce (default): every returned plan keeps every joint range (the hip's "
        "included), speed limit and torque limit the robot model gives, at every sample; "
        "where the paper's chain does not, the second stage (an optimisation) makes the "
        "motion executable, or the plan is refused naming the limit. report: the chain's "
        "plan as it is, only the knee and ankle ranges kept, the rest measured "
        "(diagnostics.joint_peaks, joint_limit_excess); for research",
        default="enforce",
    )
    swings: Literal["auto", "low", "chain"] = _m(
        "how the second stage (where it runs) shapes the crossing swings. auto (default): "
        "from the robot's atlas of solved problems where it has one (see atlas), else from "
        "plain low swings first, each solve stopped once it meets every row: the soles "
        "5-14 cm over the safety boundary, the paper's case in about 10 Ipopt iterations "
        "(about 1 s); the paper's chain's motion second where they fail. low: "
        "the same starts, but the solves from the low swings run until their cost "
        "settles: the soles 1-5 cm over the boundary, about 2-3 s (the paper's case in "
        "about 24 iterations). chain: from the paper's chain's motion first (the low "
        "swings first where it overstretches a leg): its feet keep the chain's height "
        "(soles 0.3-0.4 m over the boundary on the paper's case)",
        default="auto",
    )
    atlas: bool = _m(
        "true (default): where the robot has an atlas of solved problems (built-in robots "
        "ship theirs; stepover atlas build makes one) and the obstacle's safety boundary "
        "lies in its grid, the second stage starts from its solved neighbours (the paper's "
        "case in about 0.2 s instead of 1 s); a start that does not give a plan passing "
        "every check falls back to the chain's starts. false: never (research, baselines)",
        default=True,
    )
    plane: Literal["3d", "sagittal"] = _m(
        "3d (the default): the plan has its lateral motion (y, the body's sway, hip yaw and "
        "roll, ankle roll) and keeps the ZMP inside the soles in x and y and the yaw and roll "
        "joints within their limits: what a robot performs (needs the robot model's lateral "
        "fields: a model without them is refused with a 422 naming them). sagittal: the "
        "paper's sagittal plane alone, for research; such a plan says so (plane: sagittal) "
        "and is not executable by a real robot as it stands (no lateral sway: its ZMP is on "
        "the walking line, beside the stance sole)",
        default="3d",
    )
    enforce_hip_range: bool = _m(
        "deprecated, kept for compatibility: the hip range is always enforced now "
        "(limits=enforce, the default). true also makes the first stage (the paper's chain) "
        "hold the hip to its range while it plans, as before",
        default=False,
    )

    @field_validator("robot")
    @classmethod
    def _known_robot(cls, v: str | RobotModelIn | UrdfRobotIn) -> str | RobotModelIn | UrdfRobotIn:
        if isinstance(v, str) and v not in builtin_names():
            raise ValueError(f"unknown robot {v!r}; built-in: {builtin_names()}")
        return v


def resolve_robot(
    robot: str | RobotModelIn | UrdfRobotIn, mesh_dirs: list[str] | None = None
) -> RobotModel:
    """The core model (raises ``RobotModelError`` for an invalid mechanism). ``mesh_dirs``:
    where a URDF's meshes may be read (the CLI's URDF file); None reads no file."""
    if isinstance(robot, str):
        return get_builtin(robot)
    if isinstance(robot, UrdfRobotIn):
        from planner.robot.urdf import reduce_urdf

        return reduce_urdf(robot.urdf, urdf_spec(robot), mesh_dirs)
    return robot_from_dict(robot.model_dump(exclude_none=True))


def urdf_spec(robot: UrdfRobotIn):  # -> planner.robot.urdf.UrdfSpec (imported lazily)
    from planner.robot.model import Foot
    from planner.robot.urdf import LegJoints, UrdfSpec

    legs = {s: LegJoints(**getattr(robot.legs, s).model_dump()) for s in ("left", "right")}
    outlines = {
        k: tuple((p[0], p[1]) for p in v)
        for k, v in (robot.outlines.model_dump() if robot.outlines else {}).items()
        if v is not None
    }
    return UrdfSpec(
        left=legs["left"],
        right=legs["right"],
        trunk_link=robot.trunk_link,
        name=robot.name,
        reference_posture=dict(robot.reference_posture or {}),
        knee_bend=robot.knee_bend,
        hip_height_nominal=robot.hip_height_nominal,
        knee_min=robot.knee_min,
        foot=Foot(robot.foot.heel, robot.foot.toe) if robot.foot else None,
        ankle_height=robot.ankle_height,
        outlines=outlines,
        step_width=robot.step_width,
        foot_inner=robot.foot.inner if robot.foot else None,
        foot_outer=robot.foot.outer if robot.foot else None,
    )


def to_problem(req: PlanRequest) -> Problem:
    """The one conversion from the boundary's models to the core's dataclasses."""
    st = req.gait.step_times
    robot = resolve_robot(req.robot)
    if req.plane == "3d" and robot.frontal is None:
        raise RobotModelError(
            ("hip_width",),
            f"a plan in 3-D needs the robot's lateral fields ({', '.join(LATERAL_FIELDS)}); "
            "this model has none: give them, or ask for plane: sagittal (a sagittal-only "
            "plan, not executable by a real robot as it stands)",
        )
    return Problem(
        obstacle=Obstacle(req.obstacle.height, req.obstacle.width, req.obstacle.distance),
        margin=Margin(req.safety_margin.horizontal, req.safety_margin.vertical),
        robot=robot,
        first_leg=req.first_leg,
        sample_time=req.sample_time,
        gait=GaitOptions(
            nominal_step=req.gait.nominal_step,
            swing_height=req.gait.swing_height,
            apex_clearance=req.gait.apex_clearance,
            hip_tolerance=req.gait.hip_tolerance,
            times=StepTimes(**st.model_dump()),
        ),
        refine=RefineOptions(req.refine.enabled, req.refine.max_wall_time),
        limits=req.limits,
        swings=req.swings,
        enforce_hip_range=req.enforce_hip_range,
        plane=req.plane,
        timing_free="over_single" not in st.model_fields_set,
        atlas=req.atlas,
    )


def filled_request(req: PlanRequest) -> dict[str, Any]:
    """The request with every default filled in (the plan document's ``request``)."""
    return req.model_dump(mode="json")
