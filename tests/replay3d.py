"""A 3-D physics replay of a plan in MuJoCo (issue 27: tests of the frontal plane).

The model is built from the robot model: a free-floating pelvis carrying the trunk, each
leg's hip yaw, roll, pitch, knee, ankle pitch and roll (the contract's chain) with the
planar model's masses, CoMs and inertias, box soles (heel to toe, the frontal geometry's
inner to outer, 1 cm thick) that alone touch the floor (the soles would collide with each
other otherwise: collision filtering). Stiff position actuators replay the joints sample by
sample (linear in between, 1 ms physics steps); the floating base moves as the contacts
let it. Measured: the trunk's roll and pitch, each stance sole's tilt, the floating base,
and the contact centre of pressure (over each sample's physics steps) against the planned
ZMP.

An open-loop replay, as this is, has no balance feedback: in the step-over's 2 s single
supports the robot is an inverted pendulum with a time constant of sqrt(zc / g) = 0.29 s,
so any mismatch between plan and physics grows about e^7 over one of them. The joints'
rotor inertia (``ARMATURE``) matters: without it the stiff servos on the light links
chattered, the paper's 3-D plan rolled its soles by up to 5 deg and the centre of pressure
read 2-6 cm from the plan (a standing robot's 12 cm from its CoG); with it the plan's soles
stay within 0.4 deg. :func:`plan_motion` takes a plan document's motion (``plane: "3d"``),
with its lateral sway or without it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.robot.dynamics3d import JOINTS3D

SOLE = 0.01  # m, the sole boxes' thickness
KP, KV = 20000.0, 300.0  # N m/rad, N m s/rad: stiff (see the module docstring)
# kg m², each joint's rotor inertia: without it the stiff servos on the light links chatter
# from one physics step to the next, and the contact forces sampled every 5th step read
# the chatter (a standing robot's centre of pressure 12 cm from its CoG); a stand-in, small
# beside a geared joint's reflected rotor inertia
ARMATURE = 0.2


def mjcf(robot: Any, frontal: Any) -> str:
    ln = robot.links
    foot = robot.foot

    def inertial(link: Any) -> str:
        i = max(link.inertia, 1e-5)
        return (
            f'<inertial pos="{link.com[0]} 0 {link.com[1]}" mass="{link.mass}" '
            f'diaginertia="{i} {i} {1e-5}"/>'
        )

    legs = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        half_w = 0.5 * (frontal.inner + frontal.outer)
        y_c = sign * 0.5 * (frontal.outer - frontal.inner)
        sole = (
            f'<geom name="{side}_sole" type="box" size="{0.5 * (foot.heel + foot.toe)} {half_w} '
            f'{SOLE / 2}" pos="{0.5 * (foot.toe - foot.heel)} {y_c} '
            f'{-robot.ankle_height + SOLE / 2}" contype="1" conaffinity="0" friction="1.0"/>'
        )
        legs.append(
            f"""
      <body name="{side}_thigh" pos="0 {sign * frontal.hip_width / 2} 0">
        <joint name="{side}_hip_yaw" axis="0 0 1"/>
        <joint name="{side}_hip_roll" axis="1 0 0"/>
        <joint name="{side}_hip_pitch" axis="0 1 0"/>
        {inertial(ln.thigh)}
        <body name="{side}_shank" pos="0 0 {-robot.thigh_length}">
          <joint name="{side}_knee" axis="0 1 0"/>
          {inertial(ln.shank)}
          <body name="{side}_foot" pos="0 0 {-robot.shank_length}">
            <joint name="{side}_ankle_pitch" axis="0 1 0"/>
            <joint name="{side}_ankle_roll" axis="1 0 0"/>
            {inertial(ln.foot)}
            {sole}
          </body>
        </body>
      </body>"""
        )
    actuators = "\n".join(
        f'<position name="a_{s}_{j}" joint="{s}_{j}" kp="{KP}" kv="{KV}"/>'
        for s in ("left", "right")
        for j in JOINTS3D
    )
    return f"""
<mujoco model="{robot.name}_3d">
  <default><joint armature="{ARMATURE}"/></default>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="implicitfast"/>
  <worldbody>
    <geom name="floor" type="plane" size="20 20 0.1" contype="0" conaffinity="1"/>
    <body name="pelvis" pos="0 0 {robot.hip_height_nominal}">
      <freejoint name="root"/>
      {inertial(ln.trunk)}
      {"".join(legs)}
    </body>
  </worldbody>
  <actuator>
{actuators}
  </actuator>
</mujoco>"""


@dataclass(frozen=True)
class Replay:
    t: np.ndarray  # s, the plan's samples
    trunk_roll: np.ndarray  # rad
    trunk_pitch: np.ndarray  # rad (about +y)
    sole_tilt: dict[str, np.ndarray]  # rad, each sole's angle from flat
    cop: np.ndarray  # (n, 2) m, the contact centre of pressure (nan without contact)
    pelvis: np.ndarray  # (n, 3) m, the floating base


def plan_motion(plan: Any, sway: bool = True) -> tuple[np.ndarray, dict[str, Any]]:
    """A 3-D plan's (planner.answer.plan.Plan with ``lateral``) pelvis (n, 3) and each
    leg's six joints; ``sway=False``: the same sagittal motion with the pelvis on the
    walking line, the legs solved again for it."""
    from types import SimpleNamespace

    from planner.chain.lateral_loops import legs_3d
    from planner.checks.frontal import NAMES

    m, lat, frontal = plan.final, plan.lateral, plan.problem.robot.frontal
    if not sway:
        legs = legs_3d(plan.problem.robot, frontal, m, np.zeros(m.t.size))
        return legs.pelvis, dict(legs.joints)
    joints = {
        side: SimpleNamespace(**{j: lat.joints[f"{side}_{NAMES[j]}"] for j in JOINTS3D})
        for side in ("left", "right")
    }
    return np.stack([m.hip_x, lat.hip, m.hip_z], axis=1), joints


def replay(
    robot: Any,
    frontal: Any,
    t: np.ndarray,
    pelvis: np.ndarray,
    trunk: np.ndarray,
    joints: dict[str, Any],
) -> Replay:
    """Replay the joints (``joints[side]``: a LegJoints3D) from the plan's first pose."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(mjcf(robot, frontal))
    data = mujoco.MjData(model)
    names = [f"{s}_{j}" for s in ("left", "right") for j in JOINTS3D]
    targets = np.stack(
        [getattr(joints[n.split("_", 1)[0]], n.split("_", 1)[1]) for n in names], axis=1
    )
    qadr = [model.jnt_qposadr[model.joint(n).id] for n in names]
    # the plan's first pose: the pelvis and its pitch, the joints; the soles just on the floor
    data.qpos[0:3] = pelvis[0]
    data.qpos[3:7] = [np.cos(-trunk[0] / 2), 0.0, np.sin(-trunk[0] / 2), 0.0]
    data.qpos[qadr] = targets[0]
    mujoco.mj_forward(model, data)
    soles = {s: model.geom(f"{s}_sole").id for s in ("left", "right")}
    lowest = min(data.geom_xpos[g][2] - SOLE / 2 for g in soles.values())
    data.qpos[2] -= lowest
    mujoco.mj_forward(model, data)
    n = t.size
    steps = round((t[1] - t[0]) / model.opt.timestep)
    roll, pitch, base = np.zeros(n), np.zeros(n), np.zeros((n, 3))
    tilt = {s: np.zeros(n) for s in soles}
    cop = np.full((n, 2), np.nan)
    force = np.zeros(6)
    for k in range(n):
        nxt = targets[min(k + 1, n - 1)]
        fz_sum, p_sum = 0.0, np.zeros(2)
        for i in range(steps):
            data.ctrl[:] = targets[k] + (nxt - targets[k]) * (i + 1) / steps
            mujoco.mj_step(model, data)
            # the centre of pressure over the sample's physics steps (one step's chatters)
            for c in range(data.ncon):
                mujoco.mj_contactForce(model, data, c, force)
                fz_sum += force[0]  # the normal force (the contact frame's x is the normal)
                p_sum += force[0] * data.contact[c].pos[:2]
        w, x, y, zq = data.qpos[3:7]
        roll[k] = np.arctan2(2 * (w * x + y * zq), 1 - 2 * (x * x + y * y))
        pitch[k] = np.arcsin(np.clip(2 * (w * y - zq * x), -1, 1))
        base[k] = data.qpos[0:3]
        for s, g in soles.items():
            up = data.geom_xmat[g].reshape(3, 3)[:, 2]
            tilt[s][k] = np.arccos(np.clip(up[2], -1.0, 1.0))
        if fz_sum > 1.0:
            cop[k] = p_sum / fz_sum
    return Replay(t, roll, pitch, tilt, cop, base)
