"""planner.memory.envelope and planner.memory.limits: what a robot steps over, from its
atlas, and the limit a refusal names (issue 28)."""

from __future__ import annotations

import numpy as np
import pytest

import planner
from planner.errors import Problem
from planner.memory.atlas import Atlas, Node
from planner.memory.envelope import envelope, figure
from planner.memory.limits import limit_of
from planner.memory.store import builtin_atlas


def _grid_atlas(status: dict) -> Atlas:
    heights, widths = np.array([0.1, 0.2, 0.3]), np.array([0.08, 0.16])
    nodes = {}
    for (i, j), (s, lim) in status.items():
        nodes[(i, j)] = Node(float(heights[i]), float(widths[j]), s, lim, lim and f"by {lim}")
    return Atlas("hrp2", "d", "v", 0.005, 2.0, 1.0, heights, widths, nodes)


def test_the_envelope_reads_each_width_with_the_margins_taken_off() -> None:
    atlas = _grid_atlas(
        {
            (0, 0): ("chain", None),
            (1, 0): ("optimised", None),
            (2, 0): ("refused", "joint torque"),
            (0, 1): ("refused", "straddle"),
            (1, 1): ("refused", "straddle"),
            (2, 1): ("refused", "hip height"),
        }
    )
    env = envelope(atlas, 0.03, 0.05)
    cols = {round(c.width, 6): c for c in env.columns}
    assert set(cols) == {0.02, 0.1}
    assert cols[0.02].max_height == pytest.approx(0.15) and cols[0.02].limit_above == "joint torque"
    assert cols[0.1].max_height is None and cols[0.1].limit_above == "straddle"
    doc = env.document()
    assert doc["safety_margin"] == {"horizontal": 0.03, "vertical": 0.05}
    refused = [c for c in doc["cells"] if c["status"] == "refused"]
    assert all("limit" in c and "reason" in c for c in refused)
    # margins that leave a width of 0 drop its column
    assert [c.width for c in envelope(atlas, 0.04, 0.0).columns] == [pytest.approx(0.08)]


@pytest.mark.parametrize(("fmt", "magic"), [("png", b"\x89PNG"), ("svg", b"<?xml")])
def test_the_envelope_is_drawn(fmt, magic) -> None:
    env = envelope(builtin_atlas("hrp2"), 0.03, 0.03)
    body = figure(env, fmt)
    assert body.startswith(magic) and len(body) > 5000


REFUSALS = [
    ("obstacle too high for the leg length: the hip would have to stand above", "hip height"),
    ("obstacle too large for the leg length: straddling it", "leg span"),
    ("obstacle too large for the straddle: with the hip at most", "straddle"),
    (
        "the right knee would exceed its torque limit of 150 N m at t = 5.1 s (the paper's "
        "chain gave a plan that breaks a check — the left hip would leave its range —)",
        "joint torque",
    ),
    ("a leg cannot follow the optimised motion: ankle out of reach", "reach"),
    ("the ZMP would leave the support region by 0.010 m at t = 3.000 s", "zmp"),
    (
        "the legs could not be kept out of the safety boundary (first contact at t = 1 s)",
        "clearance",
    ),
    ("something no phrase names", "other"),
]


@pytest.mark.parametrize(("detail", "limit"), REFUSALS)
def test_a_refusal_names_its_limit_the_earliest_in_its_text(detail, limit) -> None:
    assert limit_of(detail) == limit


# the envelope against full plans at sampled cells ------------------------------------
def _cells(status: str) -> list:
    env = envelope(builtin_atlas("hrp2"), 0.03, 0.03)
    return [c for c in env.cells if c.status == status]


def _full_plan(c) -> tuple[str, str | None]:
    req = {
        "obstacle": {"height": c.height, "width": c.width, "distance": 1.0},
        "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
        "atlas": False,
    }
    try:
        plan = planner.plan(req)
    except Problem as exc:
        assert exc.slug == "obstacle-infeasible"
        return "refused", limit_of(exc.detail)
    return ("chain" if plan.second["status"] == "not_needed" else "optimised"), None


def _sample(cells: list, k: int) -> list:
    idx = np.linspace(0, len(cells) - 1, min(k, len(cells))).round().astype(int)
    return [cells[i] for i in sorted(set(idx))]


@pytest.mark.parametrize("status", ["chain", "optimised"])
def test_the_envelope_is_executable_where_it_says_so(status) -> None:
    for c in _sample(_cells(status), 2):
        assert _full_plan(c)[0] in ("chain", "optimised"), c


def test_the_envelope_is_refused_with_the_same_limit_where_it_says_so() -> None:
    refused = _cells("refused")
    fast = [c for c in refused if c.limit in ("hip height", "leg span", "straddle")]
    slow = [c for c in refused if c not in fast]
    for c in _sample(fast, 3) + _sample(slow, 1):
        assert _full_plan(c) == ("refused", c.limit), c
