"""The planar (sagittal) 7-link robot model, and the built-in HRP-2.

Paper §III: "a seven link model of HRP-2 in which all parts above the hip, including
head and arms, are integrated as one upper-body". The links are the trunk, and per leg
a thigh, a shank and a foot. Frames follow the plan contract: every link frame has its
origin at the proximal joint (trunk and thigh: the hip; shank: the knee; foot: the
ankle) and coincides with the world axes (x forward, z up) when the robot stands
upright with straight legs and flat feet; angles are counter-clockwise positive in the
x-z drawing (x right, z up).

Sources for the built-in model (public data, see ``HRP2_NOTES``):
- geometry: jrl-walkgen ``src/HRP2Specificities.xml`` (2006 robot-validated version) and the
  November 2006 step-over planner (foot 0.105 m heel / 0.1356 m toe around the ankle);
- lower-leg outline l1..l7: Guan et al., IROS 2004, as used by jrl-walkgen's step-over planner;
- masses: the public ``hrp2_14`` model, lumped into 7 links (total 56.87 kg);
- link CoMs and inertias are NOT public: stand-ins, marked in ``notes``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from planner.robot.frontal import ROLL_JOINTS, Frontal, RollJoint, hrp2_frontal

G = 9.81  # m/s², the gravity of the reference preview gains (jrl-walkgen uses 9.81)


class RobotModelError(ValueError):
    """A robot model that is not a valid planar mechanism; ``loc`` names the field."""

    def __init__(self, loc: tuple[str | int, ...], msg: str) -> None:
        super().__init__(f"{'.'.join(str(p) for p in loc)}: {msg}")
        self.loc = loc
        self.msg = msg


@dataclass(frozen=True)
class Link:
    mass: float  # kg
    com: tuple[float, float]  # m, [x, z] in the link frame
    inertia: float  # kg m², about the CoM, sagittal rotation


@dataclass(frozen=True)
class Foot:
    heel: float  # m, horizontal distance ankle -> heel (behind)
    toe: float  # m, horizontal distance ankle -> toe tip (in front)


@dataclass(frozen=True)
class Links:
    trunk: Link
    thigh: Link
    shank: Link
    foot: Link


Polyline = tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Outlines:
    """Clearance outlines in link frames; 2 points: a segment, 3 or more: a closed polygon."""

    thigh: Polyline
    shank: Polyline  # the paper's l1..l7 (front l1-l4, rear l5-l7)
    foot: Polyline


@dataclass(frozen=True)
class JointLimits:
    """Pitch joint ranges as the robot reads them (contract ``joints``), rad."""

    hip: tuple[float, float]
    knee: tuple[float, float]
    ankle: tuple[float, float]


@dataclass(frozen=True)
class JointCaps:
    """A positive bound per pitch joint kind (both legs alike): a speed limit (rad/s) or a
    torque limit (N m), as a robot description's ``<limit velocity effort>`` gives them."""

    hip: float
    knee: float
    ankle: float


@dataclass(frozen=True)
class RobotModel:
    name: str
    thigh_length: float  # m, hip pitch axis -> knee
    shank_length: float  # m, knee -> ankle
    ankle_height: float  # m, ankle above the sole
    foot: Foot
    hip_height_nominal: float  # m, walking hip height (HRP-2: half-sitting)
    knee_min: float  # rad, q_min of §IV.A: minimal knee flexion
    links: Links
    outlines: Outlines
    joint_limits: JointLimits
    speed_limits: JointCaps | None = None  # rad/s per joint; None: the robot gives none
    torque_limits: JointCaps | None = None  # N m per joint; None: the robot gives none
    # the lateral numbers (contract "The frontal plane"); None: a sagittal-only model,
    # planned only where the request asks for the sagittal plane alone
    frontal: Frontal | None = None
    notes: dict[str, str] = field(default_factory=dict, compare=False, hash=False)

    def __post_init__(self) -> None:
        _validate(self)

    # Derived quantities -------------------------------------------------------------
    @property
    def total_mass(self) -> float:  # kg
        ln = self.links
        return ln.trunk.mass + 2.0 * (ln.thigh.mass + ln.shank.mass + ln.foot.mass)

    @property
    def leg_reach(self) -> float:  # m, hip to ankle with the leg straight
        return self.thigh_length + self.shank_length

    def com_height_nominal(self) -> float:
        """Whole-body CoM height (m) standing at the nominal hip height: the cart-table zc."""
        return com_height_standing(self, self.hip_height_nominal)


def standing_angles(robot: RobotModel, hip_height: float) -> tuple[float, float]:
    """Absolute thigh and shank angles (rad) standing on flat feet with the hip straight
    above the ankle at ``hip_height`` (knee bent forward)."""
    lu, ll = robot.thigh_length, robot.shank_length
    d = min(hip_height - robot.ankle_height, lu + ll - 1e-12)
    beta = math.acos((lu * lu + d * d - ll * ll) / (2 * lu * d))
    gamma = math.acos((ll * ll + d * d - lu * lu) / (2 * ll * d))
    return beta, -gamma


def com_height_standing(
    robot: RobotModel, hip_height: float, angles: tuple[float, float] | None = None
) -> float:
    """Whole-body CoM height (m) standing on both flat feet at ``hip_height``; ``angles``
    (thigh, shank; rad) default to the hip straight above the ankles."""
    phi_t, phi_s = angles if angles is not None else standing_angles(robot, hip_height)
    ln = robot.links
    z_knee = hip_height - robot.thigh_length * math.cos(phi_t)

    def link_z(origin_z: float, phi: float, link: Link) -> float:
        return origin_z + math.sin(phi) * link.com[0] + math.cos(phi) * link.com[1]

    zs = (
        ln.trunk.mass * link_z(hip_height, 0.0, ln.trunk)
        + 2 * ln.thigh.mass * link_z(hip_height, phi_t, ln.thigh)
        + 2 * ln.shank.mass * link_z(z_knee, phi_s, ln.shank)
        + 2 * ln.foot.mass * link_z(robot.ankle_height, 0.0, ln.foot)
    )
    return zs / robot.total_mass


# Validation ---------------------------------------------------------------------------
def _finite(loc: tuple[str | int, ...], v: float) -> None:
    if not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
        raise RobotModelError(loc, f"must be a finite number, got {v!r}")


def _positive(loc: tuple[str | int, ...], v: float, upper: float) -> None:
    _finite(loc, v)
    if not 0.0 < v <= upper:
        raise RobotModelError(loc, f"must be in (0, {upper}], got {v}")


def _validate(r: RobotModel) -> None:
    if not r.name or len(r.name) > 64:
        raise RobotModelError(("name",), "must be 1 to 64 characters")
    for name in ("thigh_length", "shank_length", "ankle_height"):
        _positive((name,), getattr(r, name), 2.0)
    _positive(("foot", "heel"), r.foot.heel, 1.0)
    _positive(("foot", "toe"), r.foot.toe, 1.0)
    _finite(("knee_min",), r.knee_min)
    if not 0.0 <= r.knee_min < math.pi / 2:
        raise RobotModelError(("knee_min",), f"must be in [0, pi/2) rad, got {r.knee_min}")
    _finite(("hip_height_nominal",), r.hip_height_nominal)
    lo = r.ankle_height + abs(r.thigh_length - r.shank_length) + 0.05 * r.leg_reach
    hi = r.ankle_height + r.leg_reach * math.cos(r.knee_min / 2)
    if not lo < r.hip_height_nominal < hi:
        raise RobotModelError(
            ("hip_height_nominal",),
            f"must lie between {lo:.4f} m and {hi:.4f} m (reachable with the knee bent at "
            f"least knee_min), got {r.hip_height_nominal}",
        )
    for f in fields(r.links):
        link: Link = getattr(r.links, f.name)
        _positive(("links", f.name, "mass"), link.mass, 1000.0)
        _finite(("links", f.name, "inertia"), link.inertia)
        if not 0.0 <= link.inertia <= 100.0:
            raise RobotModelError(("links", f.name, "inertia"), "must be in [0, 100] kg m²")
        if len(link.com) != 2:
            raise RobotModelError(("links", f.name, "com"), "must be [x, z]")
        for i, c in enumerate(link.com):
            _finite(("links", f.name, "com", i), c)
            if abs(c) > 2.0:
                raise RobotModelError(("links", f.name, "com", i), "must be within 2 m")
    for f in fields(r.outlines):
        poly: Polyline = getattr(r.outlines, f.name)
        if not 2 <= len(poly) <= 64:
            raise RobotModelError(("outlines", f.name), "needs 2 to 64 points")
        for i, p in enumerate(poly):
            if len(p) != 2:
                raise RobotModelError(("outlines", f.name, i), "a point is [x, z]")
            for j, c in enumerate(p):
                _finite(("outlines", f.name, i, j), c)
                if abs(c) > 2.0:
                    raise RobotModelError(("outlines", f.name, i, j), "must be within 2 m")
        arr = np.asarray(poly, dtype=float)
        gaps = np.linalg.norm(arr[:, None, :] - arr[None, :, :], axis=-1)
        if np.any(gaps[np.triu_indices(len(arr), 1)] < 1e-9):
            # also catches a polygon closed by repeating its first point
            raise RobotModelError(("outlines", f.name), "has repeated points")
    # The sole must contain the ankle's projection, i.e. the foot outline reaches the sole.
    foot = np.asarray(r.outlines.foot)
    if not (foot[:, 0].min() <= 0.0 <= foot[:, 0].max()):
        raise RobotModelError(("outlines", "foot"), "must contain the ankle's projection")
    if abs(foot[:, 1].min() + r.ankle_height) > 1e-6:
        raise RobotModelError(
            ("outlines", "foot"), "must reach the sole, ankle_height below the ankle"
        )
    for name in ("hip", "knee", "ankle"):
        lim = getattr(r.joint_limits, name)
        _finite(("joint_limits", name, 0), lim[0])
        _finite(("joint_limits", name, 1), lim[1])
        if not -math.pi <= lim[0] < lim[1] <= math.pi:
            raise RobotModelError(("joint_limits", name), "must be [low, high] within ±pi")
    if r.joint_limits.knee[1] < r.knee_min:
        raise RobotModelError(("joint_limits", "knee"), "upper limit is below knee_min")
    for group, upper in (("speed_limits", 1000.0), ("torque_limits", 1e5)):
        caps = getattr(r, group)
        if caps is not None:
            for name in ("hip", "knee", "ankle"):
                _positive((group, name), getattr(caps, name), upper)
    if r.frontal is not None:
        _validate_frontal(r.frontal)


def _validate_frontal(f: Frontal) -> None:
    _positive(("hip_width",), f.hip_width, 2.0)
    _positive(("step_width",), f.step_width, 2.0)
    _positive(("foot", "inner"), f.inner, 1.0)
    _positive(("foot", "outer"), f.outer, 1.0)
    if f.step_width <= 2.0 * f.inner:
        raise RobotModelError(
            ("step_width",),
            f"the soles would overlap standing: must exceed twice foot.inner "
            f"({2.0 * f.inner:.4f} m), got {f.step_width}",
        )
    for name in ROLL_JOINTS:
        j = f.joints[name]
        _finite(("joint_limits", name, 0), j.low)
        _finite(("joint_limits", name, 1), j.high)
        if not -math.pi <= j.low < j.high <= math.pi:
            raise RobotModelError(("joint_limits", name), "must be [low, high] within ±pi")
        if not j.low <= 0.0 <= j.high:
            raise RobotModelError(
                ("joint_limits", name), "must contain 0 (the robot standing straight)"
            )
        for group, v, upper in (
            ("speed_limits", j.speed, 1000.0),
            ("torque_limits", j.torque, 1e5),
        ):
            if v is not None:
                _positive((group, name), v, upper)


# Built-in HRP-2 -----------------------------------------------------------------------
HRP2_NOTES = {
    "thigh_length": "0.30 m, jrl-walkgen HRP2Specificities.xml (2006)",
    "shank_length": "0.30 m, jrl-walkgen HRP2Specificities.xml (2006)",
    "ankle_height": "0.105 m, jrl-walkgen HRP2Specificities.xml (2006)",
    "foot": "heel 0.105 m, toe 0.1356 m: jrl-walkgen step-over planner, Nov. 2006",
    "hip_height_nominal": "half-sitting: 0.105 + 0.3 cos 24deg + 0.3 cos 26deg = 0.6487 m",
    "knee_min": "15 deg, q_min of the 2006 feasibility check",
    "links.*.mass": "public hrp2_14 model link masses lumped to 7 links (56.87 kg total)",
    "links.thigh.com, links.shank.com": "STAND-IN (not public): mid-length",
    "links.foot.com": "STAND-IN (not public): above the sole, mid-way heel to toe",
    "links.trunk.com": "STAND-IN (not public): chosen so the whole-body CoM is 0.814 m "
    "high in half-sitting (the cart-table zc of HRP-2)",
    "links.*.inertia": "STAND-IN (not public): uniform rods (thigh, shank), uniform boxes "
    "(trunk 0.60 x 0.30 m, foot 0.2406 x 0.105 m)",
    "outlines.shank": "l1..l7 after Guan et al. (IROS 2004), jrl-walkgen step-over planner",
    "outlines.thigh": "the thigh's axis, hip to knee",
    "outlines.foot": "the sole plate, 0.035 m thick, heel to toe",
    "joint_limits": "hrp2_14 public model pitch limits: hip [-125, 42] deg, knee [-2, 150] "
    "deg, ankle [-75, 42] deg",
    "speed_limits": "hrp2_14 URDF / HRP2JRLmainsmall.wrl (sot-torque-control, "
    "share/metapod/data/hrp2_14/) <limit velocity>: hip 4.42233, knee 3.9801, ankle 5.07937 rad/s",
    "torque_limits": "hrp2_14 URDF <limit effort> (same files): hip 151.4, knee 168.3, ankle "
    "131.6 N m; the URDF does not say whether rated or peak: used as the limit",
    "hip_width": "0.12 m: hrp2_14 URDF, LLEG_JOINT0 origin y = +0.060",
    "step_width": "0.19 m: the 2006 step-over planner's feet distance (jrl-walkgen)",
    "foot.inner, foot.outer": "sole 0.138 m wide (hrp2_14); the ankle's lateral place in it "
    "is not public: centred, 0.069 m each side (STAND-IN)",
    "frontal reduction": "the shank's 0.035 m lateral offset at the ankle (LLEG_JOINT4 origin) "
    "is reduced to the leg plane's tilt: each leg is the plane through its hip joint, knee "
    "and ankle (contract, The frontal plane); the hips stay at +-0.060 m",
    "joint_limits.hip_yaw, hip_roll, ankle_roll": "hrp2_14 URDF LLEG_JOINT0/1/5 <limit>: hip "
    "yaw [-30, 45] deg, hip roll [-20, 35] deg, ankle roll [-35, 20] deg (left leg; the "
    "right mirrored)",
    "speed_limits.hip_yaw, hip_roll, ankle_roll": "hrp2_14 URDF <limit velocity>: 3.54108, "
    "3.80952, 9.14286 rad/s",
    "torque_limits.hip_yaw, hip_roll, ankle_roll": "hrp2_14 URDF <limit effort>: 86.2, 175.4, "
    "73.1 N m",
}


def hrp2() -> RobotModel:
    lu = ll = 0.30
    ankle_h = 0.105
    heel, toe = 0.105, 0.1356
    m_trunk, m_thigh, m_shank, m_foot = 44.635, 2.076, 1.748, 2.293
    hip_h = ankle_h + 0.3 * math.cos(math.radians(24)) + 0.3 * math.cos(math.radians(26))
    foot_len, foot_h = heel + toe, 0.105
    links = Links(
        trunk=Link(m_trunk, (0.0, 0.30), m_trunk * (0.60**2 + 0.30**2) / 12),
        thigh=Link(m_thigh, (0.0, -lu / 2), m_thigh * lu**2 / 12),
        shank=Link(m_shank, (0.0, -ll / 2), m_shank * ll**2 / 12),
        foot=Link(m_foot, ((toe - heel) / 2, -0.07), m_foot * (foot_len**2 + foot_h**2) / 12),
    )
    outlines = Outlines(
        thigh=((0.0, 0.0), (0.0, -lu)),
        shank=(
            (0.0590, 0.1022),
            (0.1022, 0.0590),
            (0.1180, 0.0),
            (0.0772, -0.2253),
            (-0.0772, -0.2492),
            (-0.0163, -0.0939),
            (-0.0322, -0.0183),
        ),
        foot=((-heel, -ankle_h), (toe, -ankle_h), (toe, -0.07), (-heel, -0.07)),
    )
    d = math.radians
    model = RobotModel(
        name="hrp2",
        thigh_length=lu,
        shank_length=ll,
        ankle_height=ankle_h,
        foot=Foot(heel, toe),
        hip_height_nominal=hip_h,
        knee_min=d(15.0),
        links=links,
        outlines=outlines,
        joint_limits=JointLimits(hip=(d(-125), d(42)), knee=(d(-2), d(150)), ankle=(d(-75), d(42))),
        speed_limits=JointCaps(hip=4.42233, knee=3.9801, ankle=5.07937),
        torque_limits=JointCaps(hip=151.4, knee=168.3, ankle=131.6),
        frontal=hrp2_frontal(),
        notes=HRP2_NOTES,
    )
    # Place the trunk CoM so that the whole-body CoM is 0.814 m high in half-sitting.
    zc_target = 0.814
    half_sitting = (d(26.0), d(-24.0))  # absolute thigh/shank: joints -26, 50, -24 deg
    z0 = com_height_standing(model, hip_h, half_sitting)
    dz = (zc_target - z0) * model.total_mass / m_trunk
    trunk = replace(links.trunk, com=(0.0, round(0.30 + dz, 6)))
    return replace(model, links=replace(links, trunk=trunk))


# Plain-data conversion (JSON shape of the contract) ---------------------------------
def robot_to_dict(r: RobotModel) -> dict[str, Any]:
    ln, ol, jl = r.links, r.outlines, r.joint_limits
    d: dict[str, Any] = {
        "name": r.name,
        "thigh_length": r.thigh_length,
        "shank_length": r.shank_length,
        "ankle_height": r.ankle_height,
        "foot": {"heel": r.foot.heel, "toe": r.foot.toe},
        "hip_height_nominal": r.hip_height_nominal,
        "knee_min": r.knee_min,
        "links": {
            f.name: {
                "mass": getattr(ln, f.name).mass,
                "com": list(getattr(ln, f.name).com),
                "inertia": getattr(ln, f.name).inertia,
            }
            for f in fields(ln)
        },
        "outlines": {f.name: [list(p) for p in getattr(ol, f.name)] for f in fields(ol)},
        "joint_limits": {f.name: list(getattr(jl, f.name)) for f in fields(jl)},
        "speed_limits": _caps_dict(r.speed_limits),
        "torque_limits": _caps_dict(r.torque_limits),
        "hip_width": None,
        "step_width": None,
        "notes": dict(r.notes),
    }
    f = r.frontal
    if f is not None:
        d["hip_width"], d["step_width"] = f.hip_width, f.step_width
        d["foot"].update(inner=f.inner, outer=f.outer)
        for name, j in f.joints.items():
            d["joint_limits"][name] = [j.low, j.high]
            for group, v in (("speed_limits", j.speed), ("torque_limits", j.torque)):
                if v is not None:
                    d[group] = {**(d[group] or {}), name: v}
    return d


def _caps_dict(caps: JointCaps | None) -> dict[str, float] | None:
    return None if caps is None else {f.name: getattr(caps, f.name) for f in fields(caps)}


def _caps(d: Any, group: str) -> JointCaps | None:
    src = d.get(group)
    if src is None:
        return None
    if not isinstance(src, dict):
        raise RobotModelError((group,), "must be an object {hip, knee, ankle}")
    if not {"hip", "knee", "ankle"} & set(src):
        return None  # only the yaw and roll joints' (see _frontal)
    return JointCaps(**{k: _num((group, k), _get(d, (group, k))) for k in ("hip", "knee", "ankle")})


def _num(loc: tuple[str | int, ...], v: Any) -> float:
    # Plain JSON numbers only: a bool is not a number, a string is not one either.
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise RobotModelError(loc, f"must be a number, got {type(v).__name__}")
    return float(v)


def _pair(loc: tuple[str | int, ...], v: Any) -> tuple[float, float]:
    if not isinstance(v, list | tuple) or len(v) != 2:
        raise RobotModelError(loc, "must be a pair [x, z]")
    return _num((*loc, 0), v[0]), _num((*loc, 1), v[1])


def _get(d: Any, loc: tuple[str | int, ...]) -> Any:
    cur = d
    for i, key in enumerate(loc):
        if not isinstance(cur, dict) or key not in cur:
            raise RobotModelError(loc[: i + 1], "is required")
        cur = cur[key]
    return cur


def robot_from_dict(d: dict[str, Any]) -> RobotModel:
    """Build (and validate) a model from the contract's JSON shape; every error names
    its field (``RobotModelError.loc``). Missing ``joint_limits`` default to HRP-2's;
    missing ``speed_limits`` / ``torque_limits`` stay missing (none is invented: the plan says
    which limits it could not check); ``notes`` is optional."""
    links = {}
    for k in ("trunk", "thigh", "shank", "foot"):
        loc = ("links", k)
        links[k] = Link(
            _num((*loc, "mass"), _get(d, (*loc, "mass"))),
            _pair((*loc, "com"), _get(d, (*loc, "com"))),
            _num((*loc, "inertia"), _get(d, (*loc, "inertia"))),
        )
    outlines = {}
    for k in ("thigh", "shank", "foot"):
        pts = _get(d, ("outlines", k))
        if not isinstance(pts, list | tuple):
            raise RobotModelError(("outlines", k), "must be a list of [x, z] points")
        outlines[k] = tuple(_pair(("outlines", k, i), p) for i, p in enumerate(pts))
    jl_src = d.get("joint_limits") or robot_to_dict(hrp2())["joint_limits"]
    if not d.get("joint_limits") and d.get("hip_width") is not None:
        # joint_limits left out: HRP-2's, the yaw and roll joints' too
        d = {**d, "joint_limits": jl_src}
    jl = {
        k: _pair(("joint_limits", k), _get({"joint_limits": jl_src}, ("joint_limits", k)))
        for k in ("hip", "knee", "ankle")
    }
    name = _get(d, ("name",))
    if not isinstance(name, str):
        raise RobotModelError(("name",), "must be a string")
    notes = d.get("notes") or {}
    if not isinstance(notes, dict):
        raise RobotModelError(("notes",), "must be an object of strings")
    return RobotModel(
        name=name,
        thigh_length=_num(("thigh_length",), _get(d, ("thigh_length",))),
        shank_length=_num(("shank_length",), _get(d, ("shank_length",))),
        ankle_height=_num(("ankle_height",), _get(d, ("ankle_height",))),
        foot=Foot(
            _num(("foot", "heel"), _get(d, ("foot", "heel"))),
            _num(("foot", "toe"), _get(d, ("foot", "toe"))),
        ),
        hip_height_nominal=_num(("hip_height_nominal",), _get(d, ("hip_height_nominal",))),
        knee_min=_num(("knee_min",), _get(d, ("knee_min",))),
        links=Links(**links),
        outlines=Outlines(**outlines),
        joint_limits=JointLimits(**jl),
        speed_limits=_caps(d, "speed_limits"),
        torque_limits=_caps(d, "torque_limits"),
        frontal=_frontal(d),
        notes={str(k): str(v) for k, v in notes.items()},
    )


LATERAL_FIELDS = (
    "hip_width",
    "step_width",
    "foot.inner",
    "foot.outer",
    *(f"joint_limits.{n}" for n in ROLL_JOINTS),
)


def _lookup(d: Any, dotted: str) -> Any:
    cur = d
    for key in dotted.split("."):
        if not isinstance(cur, dict) or cur.get(key) is None:
            return None
        cur = cur[key]
    return cur


def _frontal(d: dict[str, Any]) -> Frontal | None:
    """The lateral fields (all of LATERAL_FIELDS, or none: a sagittal-only model)."""
    given = [k for k in LATERAL_FIELDS if _lookup(d, k) is not None]
    if not given:
        return None
    missing = [k for k in LATERAL_FIELDS if k not in given]
    if missing:
        raise RobotModelError(
            tuple(missing[0].split(".")),
            f"is required with the other lateral fields ({', '.join(given)} given; "
            f"missing: {', '.join(missing)})",
        )
    joints = {}
    for n in ROLL_JOINTS:
        lo, hi = _pair(("joint_limits", n), _lookup(d, f"joint_limits.{n}"))
        caps = []
        for group in ("speed_limits", "torque_limits"):
            v = _lookup(d, f"{group}.{n}")
            caps.append(None if v is None else _num((group, n), v))
        joints[n] = RollJoint(lo, hi, caps[0], caps[1])
    return Frontal(
        hip_width=_num(("hip_width",), d["hip_width"]),
        step_width=_num(("step_width",), d["step_width"]),
        inner=_num(("foot", "inner"), d["foot"]["inner"]),
        outer=_num(("foot", "outer"), d["foot"]["outer"]),
        **joints,
    )
