"""Sampled whole-body motion and the two preview loops around it (paper Fig. 2).

A :class:`Motion` is what the pattern generator and the foot planner exchange: the hip
trajectory, the trunk pitch and each foot's ankle track, at the sample time. ``legs``
turns it into the 7-link :class:`~planner.robot.kinematics.Pose` by leg inverse kinematics
(both legs, vectorised over all samples); :func:`two_loops` is Kajita's scheme: the
cart-table preview on the ZMP reference (loop 1), the multibody ZMP of the resulting
motion, and the preview on ΔZMP (loop 2) whose ΔCoG is added to the hip x.

Hip x from the cart-table CoG: hip = CoG − c0, with c0 the CoG's offset in front of the
hip standing at the nominal height (the paper approximates the CoG by the hip; the
constant offset removes the standing bias the second loop would otherwise start with).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from planner.chain.footholds import Gait, support
from planner.chain.points import rest_to_rest
from planner.chain.polynomials import Condition, boundary, fit
from planner.chain.preview import PreviewGains, preview
from planner.chain.second_loop import second_loop
from planner.problem import Side
from planner.robot.kinematics import KinematicsError, LegAngles, Pose, center_of_mass, leg_ik
from planner.robot.model import RobotModel, standing_angles
from planner.robot.multibody import MultibodyMotion, multibody


@dataclass(frozen=True)
class FootTrack:
    x: np.ndarray  # m, ankle x
    z: np.ndarray  # m, ankle z
    pitch: np.ndarray  # rad, absolute foot angle (positive lifts the toe)
    support: np.ndarray  # bool, bearing weight


@dataclass(frozen=True)
class Motion:
    t: np.ndarray  # s
    hip_x: np.ndarray  # m
    hip_z: np.ndarray  # m
    trunk: np.ndarray  # rad
    left: FootTrack
    right: FootTrack

    def foot(self, side: Side) -> FootTrack:
        return self.left if side == "left" else self.right


def legs(robot: RobotModel, m: Motion, clip: bool = False) -> Pose:
    """Leg inverse kinematics of both legs over all samples (``clip``: an ankle out of
    reach is solved at the leg's reach instead of raising, see :func:`leg_ik`)."""

    def leg(side: str, f: FootTrack) -> LegAngles:
        try:
            a = leg_ik(robot, m.hip_x, m.hip_z, f.x, f.z, f.pitch, clip=clip)
        except KinematicsError as exc:  # the same error, told in time and side
            reach = robot.thigh_length + robot.shank_length
            t = float(np.atleast_1d(m.t)[exc.sample])
            what = (
                f"the {side} ankle is out of the leg's reach at t = {t:.3f} s (hip-ankle "
                f"distance {exc.distance:.4f} m, reach {reach:.4f} m: the knee would have "
                "to overstretch)"
                if exc.distance > reach
                else f"the {side} ankle comes {exc.distance:.4f} m from the hip at t = {t:.3f} s"
            )
            raise KinematicsError(what, exc.sample, exc.distance) from None
        # A folded leg can point its shank above the horizontal: keep the angles
        # continuous in time (atan2 would wrap at ±π and break the finite differences).
        return LegAngles(np.unwrap(a.thigh), np.unwrap(a.shank), a.foot)

    return Pose(m.hip_x, m.hip_z, m.trunk, leg("left", m.left), leg("right", m.right))


def standing_cog_offset(robot: RobotModel) -> float:
    """CoG x minus hip x (m) standing at the nominal height, hip above the ankles."""
    th, sh = standing_angles(robot, robot.hip_height_nominal)
    la = LegAngles(th, sh, 0.0)
    cx, _ = center_of_mass(robot, Pose(0.0, robot.hip_height_nominal, 0.0, la, la))
    return float(cx)


def normal_swing_tracks(
    robot: RobotModel, gait: Gait, t: np.ndarray, swing_height: float
) -> dict[Side, FootTrack]:
    """Ankle tracks with ordinary swings: x by a quintic (rest to rest), z by a sextic
    rising ``swing_height`` at mid-swing (zero velocity and acceleration at both ends)."""
    out: dict[Side, FootTrack] = {}
    z0 = robot.ankle_height
    for side in ("left", "right"):
        x = np.full(t.shape, gait.x0_left if side == "left" else gait.x0_right)
        z = np.full(t.shape, z0)
        for s in gait.steps:
            if s.foot != side:
                continue
            x[t >= s.t_land] = s.x_to
            span = (t > s.t_lift) & (t < s.t_land)
            px = fit(s.t_lift, s.t_land, boundary(s.t_lift, s.x_from) + boundary(s.t_land, s.x_to))
            mid = 0.5 * (s.t_lift + s.t_land)
            pz = fit(
                s.t_lift,
                s.t_land,
                boundary(s.t_lift, z0)
                + boundary(s.t_land, z0)
                + [Condition(mid, 0, z0 + swing_height)],
            )
            x[span] = px(t[span])
            z[span] = pz(t[span])
        out[side] = FootTrack(x, z, np.zeros(t.shape), support(gait, side, t))
    return out


# The low crossing swings (low_crossing_swings): the sole's rise above the safety
# boundary's top, and the share of the swing at each end in which the ankle rises or
# descends. Measured on the grid (docs/decisions.md): 0.03 and 0.02 m lead to motions
# whose soles pass 1-3 cm over the boundary; 0.08 m, or a 0.4 share, refused 0.10 x 0.20 m.
# A 0.2 share instead of 0.3 (the foot up sooner, the leg less stretched as it goes):
# 0.20 x 0.10 m from them in 28 iterations (97 at 0.3, with a kinematic first solve),
# 0.15 x 0.10 m too (40, its soles 2 cm over instead of the chain's 37), grid 23 (22).
LOW_LIFT = 0.03  # m
LOW_RISE = 0.2  # of the swing's duration


def low_crossing_swings(robot: RobotModel, gait: Gait, m: Motion, top: float) -> Motion:
    """``m`` with both crossing swings replaced by plain arcs, a warm start for the second
    stage (planner.optimisation) that is not the paper's: the ankle x goes rest to rest
    from lift-off to touch-down, the sole rises (rest to rest, over the first LOW_RISE of
    the swing) to LOW_LIFT above the boundary's ``top`` (m), stays there and comes down
    the same way, the foot flat. It ignores the legs (the optimisation makes them
    reach and clear the boundary): where the chain finds no collision-free intermediate
    posture (P1/P2) this is the only start, and where the chain's swing is a poor start
    (it passes 0.3 m above the boundary: Ipopt kept that height, or refused) often a
    better one."""
    tracks = {"left": m.left, "right": m.right}
    for s in gait.steps:
        if s.kind not in ("first_over", "second_over"):
            continue
        span = (m.t >= s.t_lift) & (m.t <= s.t_land)
        u = (m.t[span] - s.t_lift) / (s.t_land - s.t_lift)
        up = rest_to_rest(np.clip(np.minimum(u, 1.0 - u) / LOW_RISE, 0.0, 1.0))
        f = tracks[s.foot]
        x, z, pitch = f.x.copy(), f.z.copy(), f.pitch.copy()
        x[span] = s.x_from + (s.x_to - s.x_from) * rest_to_rest(u)
        z[span] = robot.ankle_height + (top + LOW_LIFT) * up
        pitch[span] = 0.0
        tracks[s.foot] = replace(f, x=x, z=z, pitch=pitch)
    return replace(m, left=tracks["left"], right=tracks["right"])


@dataclass(frozen=True)
class TwoLoops:
    first: Motion  # the motion with the hip of the first (cart-table) loop
    final: Motion  # the motion after the second loop
    mb_first: MultibodyMotion
    mb_final: MultibodyMotion
    pose_final: Pose
    cog_preview: np.ndarray  # m, loop-1 cart-table CoG x


def two_loops(
    robot: RobotModel,
    gains: PreviewGains,
    zmp_ref: np.ndarray,
    base: Motion,
) -> TwoLoops:
    """Loop 1, multibody ZMP, loop 2 (Fig. 2), for feet fixed in advance (ordinary
    walking; the step-over chain with its foot planner between the loops is
    planner.pipeline)."""
    T = gains.T
    c0 = standing_cog_offset(robot)
    cog1 = preview(gains, zmp_ref).x
    m1 = replace(base, hip_x=cog1 - c0)
    mb1 = multibody(robot, legs(robot, m1), T)
    dx = second_loop(gains, zmp_ref, mb1.zmp)
    m2 = replace(m1, hip_x=m1.hip_x + dx)
    pose2 = legs(robot, m2)
    mb2 = multibody(robot, pose2, T)
    return TwoLoops(m1, m2, mb1, mb2, pose2, cog1)


def hip_height_profile(robot: RobotModel, gait: Gait, t: np.ndarray, z_ds: float) -> np.ndarray:
    """Nominal height, to Z_hDS over the step before, back over the step after (quintics
    at rest at both ends, spread over the whole step so the ZMP is disturbed little)."""
    zn = robot.hip_height_nominal
    before = next(s for s in gait.steps if s.kind == "before")
    after = next(s for s in gait.steps if s.kind == "after")
    a0, a1 = before.t_lift - before.double, before.t_land
    b0, b1 = after.t_lift - after.double, after.t_land
    up = fit(a0, a1, boundary(a0, zn) + boundary(a1, z_ds))
    down = fit(b0, b1, boundary(b0, z_ds) + boundary(b1, zn))
    return np.select([t <= a0, t < a1, t <= b0, t < b1], [zn, up(t), z_ds, down(t)], zn)
