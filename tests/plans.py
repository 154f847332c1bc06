"""Plans shared by the test modules: one computation per request and test session.

A plan through the second stage costs seconds; the golden digests (tests/test_golden.py),
the second stage's grid (tests/test_executable.py) and the refinement's sample
(tests/test_refine.py) ask for the same requests, so each is planned once per process.
Callers must not change what they get (documents are made afresh by ``document()``, but
a plan's diagnostics dict is shared).
"""

from __future__ import annotations

import functools
import json
from typing import Any

import planner
from planner.errors import Problem


@functools.cache
def _planned(key: str) -> Any:
    try:
        return planner.plan(json.loads(key))
    except Problem as exc:
        return exc


def planned(request: dict[str, Any]) -> Any:
    """The request's Plan, or the Problem it was refused with."""
    return _planned(json.dumps(request, sort_keys=True))


def plan_of(request: dict[str, Any]) -> Any:
    """The request's Plan; raises its Problem when refused."""
    out = planned(request)
    if isinstance(out, Problem):
        raise out
    return out


# The packaged biped's leg joints (planner/data/biped.urdf), the yaw and roll ones too.
BIPED_LEGS = {
    s: {
        "hip": f"{s}_hip_pitch",
        "knee": f"{s}_knee",
        "ankle": f"{s}_ankle_pitch",
        "hip_yaw": f"{s}_hip_yaw",
        "hip_roll": f"{s}_hip_roll",
        "ankle_roll": f"{s}_ankle_roll",
    }
    for s in ("left", "right")
}
