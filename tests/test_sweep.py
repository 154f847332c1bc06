"""planner.sweep: an atlas built node by node, on Dask or serially, resumable and
deterministic (issue 28)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from planner.memory.atlas import load
from planner.sweep.build import Grid, build_atlas, build_for
from planner.sweep.node import NodeSpec, node_request, solve_node

pytest.importorskip("distributed")

# three boundaries around the paper's case's (0.23 x 0.11 m): about 2.5 s a node
GRID = Grid((0.23,), (0.08, 0.12, 0.16))
ROOT = Path(__file__).resolve().parents[1]


def test_a_node_is_planned_as_its_obstacle_with_three_cm_margins() -> None:
    req = node_request(NodeSpec("hrp2", 0.23, 0.11))
    assert req["obstacle"] == {"height": 0.2, "width": 0.05, "distance": 1.0}
    assert req["atlas"] is False


def test_a_refused_node_names_its_limit() -> None:
    node = solve_node(NodeSpec("hrp2", 0.75, 0.12))
    assert node.status == "refused" and node.solution is None
    assert node.limit == "hip height", node.reason


@pytest.fixture(scope="module")
def serial(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("serial")
    build_atlas(build_for("hrp2", GRID, d / "nodes"), d / "atlas.npz", workers=1)
    return d / "atlas.npz"


def test_two_dask_workers_build_the_same_atlas_as_one_process(serial, tmp_path) -> None:
    seen = []
    atlas, path, _, _ = build_atlas(
        build_for("hrp2", GRID, tmp_path / "nodes"),
        tmp_path / "atlas.npz",
        workers=2,
        tick=lambda done, total: seen.append((done, total)),
    )
    assert seen[-1] == (3, 3) and len(seen) == 3
    assert path.read_bytes() == serial.read_bytes()
    assert all(n.status == "optimised" and n.solution is not None for n in atlas.nodes.values())


def test_a_killed_build_resumes_where_it_stopped(serial, tmp_path) -> None:
    nodes = tmp_path / "nodes"
    script = textwrap.dedent(
        f"""
        from pathlib import Path
        from planner.sweep.build import Grid, build_atlas, build_for
        grid = Grid({GRID.heights!r}, {GRID.widths!r})
        out = Path({str(tmp_path / "x.npz")!r})
        build_atlas(build_for("hrp2", grid, Path({str(nodes)!r})), out)
        """
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env, start_new_session=True)
    try:
        t0 = time.monotonic()
        while not list(nodes.glob("node-*.npz")) and time.monotonic() - t0 < 120:
            time.sleep(0.2)
        assert list(nodes.glob("node-*.npz")), "no node finished"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done_before = sorted(p.name for p in nodes.glob("node-*.npz"))
    assert 1 <= len(done_before) < 3
    assert not (tmp_path / "x.npz").exists()
    build = build_for("hrp2", GRID, nodes)
    left = build.todo()
    assert len(left) == 3 - len(done_before)
    planned = []
    _, path, _, _ = build_atlas(build, tmp_path / "x.npz", tick=lambda d, t: planned.append(d))
    assert len(planned) == len(left)  # only what was left
    assert path.read_bytes() == serial.read_bytes()


def test_a_node_file_of_another_robot_model_is_planned_again(serial, tmp_path) -> None:
    import shutil

    build = build_for("hrp2", GRID, tmp_path / "nodes")
    src = build_for("hrp2", GRID, serial.parent / "nodes")
    shutil.copytree(src.directory, build.directory)
    assert build.todo() == []
    from planner.robot.model import robot_to_dict

    heavier = robot_to_dict(build.model)
    heavier["links"]["trunk"]["mass"] += 1.0
    other = build_for(heavier, GRID, build.directory)
    assert len(other.todo()) == 3


def test_the_atlas_file_names_its_robot_version_and_grid(serial) -> None:
    atlas = load(serial)
    assert atlas.robot == "hrp2" and atlas.distance == 1.0 and atlas.over_single == 2.0
    np.testing.assert_allclose(atlas.widths, GRID.widths)
    assert atlas.version
