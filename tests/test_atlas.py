"""planner.memory.atlas: the file, the interpolated warm starts, who it serves."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from planner.memory.atlas import (
    Atlas,
    AtlasError,
    Attempt,
    Node,
    load,
    pack_multipliers,
    robot_digest,
    save,
    unpack_multipliers,
)
from planner.memory.store import builtin_atlas
from planner.optimisation.solve import Solution
from planner.robot.builtin import builtin_robots

ATT = Attempt(0.7854, 0.02, None)
SHORT = Attempt(0.7854, 0.0, None)


def _node(h: float, w: float, value: float, status: str = "optimised", att=ATT) -> Node:
    sol = Solution(np.full(4, value), np.full(6, 10.0 * value + 2.0), np.zeros(0))
    return Node(h, w, status, attempt=att, iterations=9, solution=sol, free=4)


def _atlas(nodes: dict) -> Atlas:
    robot = builtin_robots()["hrp2"]
    return Atlas(
        "hrp2",
        robot_digest(robot),
        "test",
        0.005,
        2.0,
        1.0,
        np.array([0.2, 0.24]),
        np.array([0.08, 0.12]),
        nodes,
    )


def test_a_hint_is_the_bilinear_blend_of_its_cells_corners() -> None:
    # x = h + 10 w at each corner: bilinear interpolation is exact for it
    nodes = {
        (i, j): _node(h, w, h + 10 * w)
        for i, h in enumerate((0.2, 0.24))
        for j, w in enumerate((0.08, 0.12))
    }
    hint = _atlas(nodes).hint(0.21, 0.11)
    assert hint is not None and hint.attempt == ATT and not hint.chain_first
    np.testing.assert_allclose(hint.solution.x, 0.21 + 1.1, rtol=1e-9)
    np.testing.assert_allclose(hint.solution.lam_g, 10 * (0.21 + 1.1) + 2, rtol=1e-9)
    weights = sorted(c[2] for c in hint.corners)
    np.testing.assert_allclose(
        weights, sorted([0.75 * 0.25, 0.75 * 0.75, 0.25 * 0.25, 0.25 * 0.75])
    )


def test_a_hint_uses_the_straddle_most_of_its_weight_used_and_skips_the_unsolved() -> None:
    nodes = {
        (0, 0): _node(0.2, 0.08, 1.0),
        (0, 1): _node(0.2, 0.12, 2.0, att=SHORT),
        (1, 0): Node(0.24, 0.08, "refused", "joint torque", "why"),
        (1, 1): _node(0.24, 0.12, 3.0, att=SHORT),
    }
    hint = _atlas(nodes).hint(0.23, 0.115)  # nearest (1, 1): SHORT holds most weight
    assert hint is not None and hint.attempt == SHORT
    assert {(c[0], c[1]) for c in hint.corners} == {(0.2, 0.12), (0.24, 0.12)}
    assert 2.0 < float(hint.solution.x[0]) < 3.0


def test_a_corner_without_a_solution_is_extrapolated_from_the_two_nodes_beyond_it() -> None:
    # x = h + 10 w on a 3 x 2 grid whose top right node is refused: the linear
    # extrapolation from the two nodes below it is exact, so the blend is too
    heights, widths = (0.2, 0.22, 0.24), (0.08, 0.12)
    nodes = {
        (i, j): _node(h, w, h + 10 * w) for i, h in enumerate(heights) for j, w in enumerate(widths)
    }
    nodes[(2, 1)] = Node(0.24, 0.12, "refused", "reach", "out of reach")
    atlas = replace(_atlas(nodes), heights=np.array(heights), widths=np.array(widths))
    hint = atlas.hint(0.235, 0.11)
    assert hint is not None and len(hint.corners) == 4
    np.testing.assert_allclose(hint.solution.x, 0.235 + 1.1, rtol=1e-9)
    # without the nodes beyond it (a 2-row grid) the refused corner is left out
    two = {k: v for k, v in nodes.items() if k[0] >= 1}
    two = {(i - 1, j): v for (i, j), v in two.items()}
    short = replace(_atlas(two), heights=np.array(heights[1:]), widths=np.array(widths))
    assert len(short.hint(0.235, 0.11).corners) == 3


def test_no_hint_outside_the_grid_or_without_a_solved_corner() -> None:
    nodes = {(i, j): Node(0.2, 0.08, "refused", "straddle", "x") for i in (0, 1) for j in (0, 1)}
    atlas = _atlas(nodes)
    assert atlas.hint(0.22, 0.1) is None
    assert _atlas({(0, 0): _node(0.2, 0.08, 1.0)}).hint(0.3, 0.1) is None
    assert _atlas({(0, 0): _node(0.2, 0.08, 1.0)}).hint(0.22, 0.07) is None


def test_chain_first_only_where_every_corner_is_the_chains() -> None:
    nodes = {(i, j): _node(0.2, 0.08, 1.0, "chain") for i in (0, 1) for j in (0, 1)}
    hint = _atlas(nodes).hint(0.22, 0.1)
    assert hint is not None and hint.chain_first
    nodes[(1, 1)] = _node(0.24, 0.12, 1.0)
    hint = _atlas(nodes).hint(0.22, 0.1)
    assert hint is not None and not hint.chain_first


def test_the_file_round_trips(tmp_path) -> None:
    nodes = {
        (0, 0): _node(0.2, 0.08, 0.5),
        (0, 1): Node(0.2, 0.12, "refused", "zmp", "the ZMP would leave"),
        (1, 0): _node(0.24, 0.08, 0.25, "chain", att=Attempt(0.4363, 0.0, 1.2)),
    }
    atlas = _atlas(nodes)
    size = save(atlas, tmp_path / "a.npz")
    assert size == (tmp_path / "a.npz").stat().st_size
    back = load(tmp_path / "a.npz")
    assert back.digest == atlas.digest and back.robot == "hrp2"
    np.testing.assert_array_equal(back.heights, atlas.heights)
    for key, n in nodes.items():
        m = back.nodes[key]
        assert (m.status, m.limit, m.reason, m.attempt) == (n.status, n.limit, n.reason, n.attempt)
        if n.solution is not None:
            assert m.solution is not None
            np.testing.assert_allclose(m.solution.x, n.solution.x, rtol=1e-7)
            np.testing.assert_allclose(m.solution.lam_g, n.solution.lam_g, rtol=2e-3)


def test_multipliers_keep_a_few_parts_in_a_thousand_and_drop_the_small() -> None:
    lam = np.array([-3e5, -12.0, -0.5, 0.0, 0.99, 1.0, 7.5, 2e4])
    back = unpack_multipliers(pack_multipliers(lam))
    big = np.abs(lam) >= 1.0
    np.testing.assert_allclose(back[big], lam[big], rtol=5e-3)
    assert np.all(back[~big] == 0.0)


def test_a_file_that_is_no_atlas_is_refused(tmp_path) -> None:
    bad = tmp_path / "atlas-x.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(AtlasError):
        load(bad)
    np.savez(tmp_path / "other.npz", meta=np.frombuffer(b'{"format": 99}', "u1"))
    with pytest.raises(AtlasError, match="format 99"):
        load(tmp_path / "other.npz")


def test_an_atlas_serves_only_its_robot_model_sample_time_and_timing() -> None:
    atlas = builtin_atlas("hrp2")
    robot = builtin_robots()["hrp2"]
    assert atlas.serves(robot, 0.005, 2.0)
    assert not atlas.serves(robot, 0.01, 2.0)
    assert not atlas.serves(robot, 0.005, 1.2)
    heavier = replace(
        robot, links=replace(robot.links, trunk=replace(robot.links.trunk, mass=40.0))
    )
    assert not atlas.serves(heavier, 0.005, 2.0)


def test_the_packaged_atlas_is_small_and_covers_the_grid() -> None:
    from planner.memory.store import PACKAGE_DIR

    path = PACKAGE_DIR / "atlas-hrp2.npz"
    assert path.stat().st_size < 2_500_000
    atlas = builtin_atlas("hrp2")
    assert len(atlas.nodes) == atlas.heights.size * atlas.widths.size
    # the paper's case (0.20 x 0.05 m, 3 cm margins) lies inside, with solved corners
    hint = atlas.hint(0.23, 0.11)
    assert hint is not None and len(hint.corners) >= 2
