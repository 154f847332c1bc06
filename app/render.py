"""Turning planner documents into response bytes: finiteness check, JSON, CSV, pictures,
timings.

No web framework here: the pool workers and the CLI use these functions too, so the API and
the command line give byte-identical answers.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from planner.api import dumps

# The CSV columns: (header name with unit, path into ``trajectory``). Explicit rather than
# derived from the document so the column order and names are a stable interface.
_SIDE_COLUMNS = [
    ("knee_x_m", ("knee", "x")),
    ("knee_z_m", ("knee", "z")),
    ("ankle_x_m", ("ankle", "x")),
    ("ankle_z_m", ("ankle", "z")),
    ("foot_pitch_rad", ("foot_pitch",)),
    ("support", ("support",)),
]


def _joint_columns(joints: tuple[str, ...]) -> list[tuple[str, tuple[str, ...]]]:
    """The angle, speed, acceleration and torque columns of these joints, both legs."""
    return [
        (f"{key}_{side}_{joint}_{unit}", (key, f"{side}_{joint}"))
        for key, unit in (
            ("joints", "rad"),
            ("joint_velocities", "rad_s"),
            ("joint_accelerations", "rad_s2"),
            ("joint_torques", "N_m"),
        )
        for side in ("left", "right")
        for joint in joints
    ]


CSV_COLUMNS: list[tuple[str, tuple[str, ...]]] = [
    ("t_s", ("t",)),
    ("zmp_ref_m", ("zmp_ref",)),
    ("zmp_first_loop_m", ("zmp_first_loop",)),
    ("zmp_m", ("zmp",)),
    ("cog_x_m", ("cog", "x")),
    ("cog_z_m", ("cog", "z")),
    ("hip_x_m", ("hip", "x")),
    ("hip_z_m", ("hip", "z")),
    ("trunk_pitch_rad", ("trunk_pitch",)),
    *[
        (f"{side}_{name}", (side, *path))
        for side in ("left", "right")
        for name, path in _SIDE_COLUMNS
    ],
    *_joint_columns(("hip", "knee", "ankle")),
]

# A plan in 3-D (``plane``: "3d") adds its lateral columns after these, so that the
# sagittal columns keep their places.
LATERAL_CSV_COLUMNS: list[tuple[str, tuple[str, ...]]] = [
    ("zmp_ref_y_m", ("zmp_ref_y",)),
    ("zmp_first_loop_y_m", ("zmp_first_loop_y",)),
    ("zmp_y_m", ("zmp_y",)),
    ("cog_y_m", ("cog", "y")),
    ("hip_y_m", ("hip", "y")),
    *[
        (f"{side}_{point}_y_m", (side, point, "y"))
        for side in ("left", "right")
        for point in ("knee", "ankle")
    ],
    *_joint_columns(("hip_yaw", "hip_roll", "ankle_roll")),
]


def csv_columns(doc: Mapping[str, Any]) -> list[tuple[str, tuple[str, ...]]]:
    """The CSV's columns for this document: the lateral ones too for a plan in 3-D."""
    return CSV_COLUMNS + (LATERAL_CSV_COLUMNS if doc.get("plane") == "3d" else [])


def first_non_finite(doc: Any, path: str = "") -> str | None:
    """Path of the first NaN/Infinity in a document (arrays included), or None.

    orjson writes ``null`` for a NaN inside a numpy array, so a broken computation would
    otherwise reach the client looking like valid JSON."""
    if isinstance(doc, Mapping):
        for k, v in doc.items():
            hit = first_non_finite(v, f"{path}.{k}" if path else str(k))
            if hit is not None:
                return hit
    elif isinstance(doc, np.ndarray):
        if doc.dtype.kind in "fc" and not bool(np.isfinite(doc).all()):
            return f"{path}[{int(np.flatnonzero(~np.isfinite(doc.ravel()))[0])}]"
        if doc.dtype == object:
            return first_non_finite(doc.tolist(), path)
    elif isinstance(doc, list | tuple):
        for i, v in enumerate(doc):
            hit = first_non_finite(v, f"{path}[{i}]")
            if hit is not None:
                return hit
    elif isinstance(doc, float | np.floating) and not math.isfinite(float(doc)):
        return path
    return None


# The wall-clock fields of the second stage's and the refinement's blocks: those of
# planner.optimisation.second_stage.WALL_CLOCK (a test holds them equal), named here so that
# the event loop's process does not import the optimisation's modules (0.7 s).
WALL_CLOCK = ("solve_time", "build_time")


def without_timings(doc: dict[str, Any]) -> dict[str, Any]:
    """The document with ``diagnostics.timings_ms`` emptied and the second stage's and the
    refinement's solve and build times left out (a shallow copy, input untouched; they are
    among the timings too, and so in Server-Timing).

    Timings are wall-clock measurements, the one thing that differs between identical
    requests; without them the bytes are a pure function of the request."""
    diag = doc.get("diagnostics")
    if not isinstance(diag, Mapping) or "timings_ms" not in diag:
        return doc
    out = {**doc, "diagnostics": {**diag, "timings_ms": {}}}
    for block in ("second_stage", "refinement"):
        part = doc.get(block)
        if isinstance(part, Mapping):
            out[block] = {k: v for k, v in part.items() if k not in WALL_CLOCK}
    return out


def timings_of(doc: Mapping[str, Any]) -> dict[str, float]:
    diag = doc.get("diagnostics")
    t = diag.get("timings_ms") if isinstance(diag, Mapping) else None
    if not isinstance(t, Mapping):
        return {}
    return {str(k): float(v) for k, v in t.items() if isinstance(v, int | float)}


def to_json(doc: Any) -> bytes:
    return dumps(doc)


def _column(traj: Mapping[str, Any], path: tuple[str, ...]) -> np.ndarray:
    node: Any = traj
    for key in path:
        node = node[key]
    arr = np.asarray(node)
    if arr.dtype == bool:
        return arr.astype(np.int8)  # 1 while the foot bears weight: numeric tools read it
    return arr


def csv_lines(doc: Mapping[str, Any]) -> Iterator[str]:
    traj = doc["trajectory"]
    columns = csv_columns(doc)
    cols = [_column(traj, path).tolist() for _, path in columns]
    n = len(cols[0])
    if any(len(c) != n for c in cols):
        raise ValueError("trajectory arrays differ in length")
    yield ",".join(name for name, _ in columns)
    # repr() of a Python float is the shortest text that reads back to the same double, so
    # the CSV loses nothing against the JSON and stays deterministic.
    for row in zip(*cols, strict=True):
        yield ",".join(map(repr, row))


def to_csv(doc: Mapping[str, Any]) -> bytes:
    return ("\n".join(csv_lines(doc)) + "\n").encode()


def to_picture(doc: dict[str, Any], fmt: str) -> bytes:
    """``png``/``svg``: the ``stepover plot`` figure; ``gif``: the animated crossing."""
    # Imported here: matplotlib costs a second to load, and JSON/CSV answers never need it.
    if fmt == "gif":
        from planner.answer.animation import render_gif

        return render_gif(doc)
    from planner.answer.figures import render

    return render(doc, fmt)
