"""Built-in robots reduced from the URDFs of the ``example-robot-data`` package.

That package (PyPI, about 400 MB of URDFs and meshes) and pinocchio are the optional
``robots`` extra (``pip install 'stepover[robots]'``): the base install works without them
and says which built-ins need them (``robots_extra_missing``). A model is reduced by
planner.robot.urdf (about a second with its meshes, and pinocchio's 80 MB in the process)
once, into the disk cache (:mod:`planner.cache`, keyed by the URDF, the SRDF and the
versions of example-robot-data and pinocchio); every later process reads its JSON.

Talos: ``talos_data/robots/talos_reduced.urdf`` (PAL Robotics, Apache-2.0), the legs'
``leg_*_3/4/5_joint`` as hip, knee, ankle pitch and ``leg_*_1/2/6_joint`` as hip yaw (axis
z), hip roll and ankle roll (axis x); arms, head and torso held at the ``half_sitting`` group
state of ``talos_data/srdf/talos.srdf``; the walking height from that posture's knee
(0.859395 rad). Its lateral fields come from the URDF (planner.robot.urdf): hips and ankles
at y = ±0.085 m (the legs have no lateral offset below ``leg_*_1_joint``), so hip width and
step width 0.17 m; the sole (``leg_*_6_link``'s collision mesh) 0.067 m each side of the
ankle.

The cache key holds TALOS_FORMAT and the reduction's source (planner/robot/urdf.py and this
module): a model cached by another reduction (one without the lateral fields) is rebuilt.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import json
import os
import sys
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

from planner.cache import Entry, cache_dir, locked
from planner.robot import urdf as urdf_module
from planner.robot.model import RobotModel, RobotModelError, hrp2, robot_from_dict, robot_to_dict
from planner.robot.urdf import LegJoints, UrdfSpec, reduce_urdf

ROBOTS_EXTRA = "pip install 'stepover[robots]' (example-robot-data and pin)"
TALOS_URDF = "example-robot-data/robots/talos_data/robots/talos_reduced.urdf"
TALOS_SRDF = "example-robot-data/robots/talos_data/srdf/talos.srdf"
# Bumped whenever the cached model's content changes (2: the lateral fields, ``frontal``).
TALOS_FORMAT = "2"


def _share_dir() -> str:
    """The directory holding example-robot-data's files (the ``package://`` root)."""
    import importlib.metadata as md

    try:
        dist = md.distribution("example-robot-data")
    except md.PackageNotFoundError:
        raise RobotModelError(("robot",), f"the built-in needs {ROBOTS_EXTRA}") from None
    return str(dist.locate_file("cmeel.prefix/share"))


@functools.cache
def robots_extra_missing() -> str | None:
    """Why the URDF-based built-ins are unavailable, or None when they are."""
    import importlib.util

    try:
        _share_dir()
    except RobotModelError:
        return f"needs {ROBOTS_EXTRA}"
    return None if importlib.util.find_spec("pinocchio") is not None else f"needs {ROBOTS_EXTRA}"


def _half_sitting(srdf: str) -> dict[str, float]:
    """The SRDF's ``half_sitting`` group state: joint name -> value (1-DoF joints)."""
    root = ET.parse(srdf).getroot()
    state = next(s for s in root.iter("group_state") if s.get("name") == "half_sitting")
    out = {}
    for j in state.iter("joint"):
        vals = (j.get("value") or "").split()
        if len(vals) == 1:
            out[str(j.get("name"))] = float(vals[0])
    return out


def talos() -> RobotModel:
    """PAL Robotics' Talos (example-robot-data ``talos_reduced.urdf``, Apache-2.0): arms,
    head and torso held at the SRDF's half-sitting, legs straight; walking height from the
    half-sitting knee (0.859395 rad). From the disk cache when it holds this reduction."""
    share = _share_dir()
    with open(os.path.join(share, TALOS_URDF), encoding="utf-8") as f:
        xml = f.read()
    with open(os.path.join(share, TALOS_SRDF), encoding="utf-8") as f:
        srdf = f.read()
    h = hashlib.sha256(f"talos-format-{TALOS_FORMAT}\n".encode())
    h.update((xml + srdf).encode())
    for dist in ("example-robot-data", "pin"):
        h.update(importlib.metadata.version(dist).encode())
    for module in (urdf_module, sys.modules[__name__]):  # the reduction's own code
        h.update(Path(str(module.__file__)).read_bytes())
    entry = Entry(cache_dir() / f"talos-{h.hexdigest()[:16]}.json", h.hexdigest())
    if entry.why_not() is None:
        return robot_from_dict(json.loads(entry.payload.read_text()))
    model = _reduce_talos(share, xml)
    try:
        with locked(entry.payload.parent, entry.payload.name):
            entry.commit_text(json.dumps(robot_to_dict(model)), {})
    except OSError:
        pass  # a cache directory not writable: reduced again by the next process
    return model


def _talos_leg(side: str) -> LegJoints:
    """leg_<side>_1..6_joint: hip yaw (z), hip roll (x), hip pitch, knee, ankle pitch (y),
    ankle roll (x), as their URDF axes say."""
    j = [f"leg_{side}_{i}_joint" for i in range(1, 7)]
    return LegJoints(hip=j[2], knee=j[3], ankle=j[4], hip_yaw=j[0], hip_roll=j[1], ankle_roll=j[5])


def _reduce_talos(share: str, xml: str) -> RobotModel:
    hs = _half_sitting(os.path.join(share, TALOS_SRDF))
    spec = UrdfSpec(
        left=_talos_leg("left"),
        right=_talos_leg("right"),
        name="talos",
        reference_posture={k: v for k, v in hs.items() if not k.startswith("leg_")},
        knee_bend=hs["leg_left_4_joint"],
    )
    model = reduce_urdf(xml, spec, mesh_dirs=[share])
    notes = {
        **model.notes,
        "source": "example-robot-data talos_data/robots/talos_reduced.urdf (PAL Robotics, "
        "Apache-2.0), reduced by planner.robot.urdf; arms, head, torso at talos.srdf half_sitting",
    }
    return replace(model, notes=notes)


@functools.cache
def cached_builtin(name: str) -> RobotModel:
    """A URDF-based built-in, reduced once per process (about a second with its meshes)."""
    if name != "talos":
        raise RobotModelError(("robot",), f"no URDF-based built-in {name!r}")
    return talos()


# Built-ins reduced from a URDF shipped by example-robot-data (the ``robots`` extra).
URDF_BUILTINS = ("talos",)


def builtin_names() -> list[str]:
    """Every built-in name, including those that need the optional ``robots`` extra."""
    return sorted(("hrp2", *URDF_BUILTINS))


def unavailable_builtins() -> dict[str, str]:
    """Built-ins this install cannot load, with what they need (empty with the extra)."""
    missing = robots_extra_missing()
    return {} if missing is None else dict.fromkeys(URDF_BUILTINS, missing)


def builtin_robots() -> dict[str, RobotModel]:
    """The built-in models this install can load, by name (a fresh dict: models are
    immutable; the URDF-based ones are reduced once per process)."""
    robots = {"hrp2": hrp2()}
    for name in URDF_BUILTINS:
        if name not in unavailable_builtins():
            robots[name] = cached_builtin(name)
    return robots


def get_builtin(name: str) -> RobotModel:
    if name == "hrp2":
        return hrp2()
    if name not in builtin_names():
        raise RobotModelError(("robot",), f"unknown robot {name!r}; built-in: {builtin_names()}")
    why = unavailable_builtins().get(name)
    if why is not None:
        raise RobotModelError(("robot",), f"the built-in robot {name!r} {why}")
    return cached_builtin(name)
