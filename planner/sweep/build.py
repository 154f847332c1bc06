"""An atlas built: the grid, the directory of finished nodes, the atlas file.

The sweep is resumable and deterministic:

- each finished node is written at once to its own file in the build's directory (whole
  or not at all: planner.memory.atlas.write_npz), named by its grid indices and holding
  the robot model's digest and the package version; a build that is stopped (killed,
  a machine lost) and started again plans only the nodes without a valid file;
- a node depends on its boundary alone (planner.sweep.node: no atlas, no state of the
  process that planned it, one BLAS thread), so the atlas is the same from 1, 2 or N
  workers, in any order: the file is assembled from the node files in grid order.

The one exception: a node the second stages refuse only when the service's time budget
runs out (planner.pipeline.run.SECOND_STAGE_BUDGET_S, a wall-clock limit) could be
answered otherwise on a faster or a less loaded machine; on HRP-2's grid every refusal
came well within it (docs/performance.md).
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.answer.schemas import PlanRequest, resolve_robot, to_problem
from planner.cache import versions
from planner.memory.atlas import Atlas, Node, pack_node, robot_digest, save, unpack_node, write_npz
from planner.memory.store import atlas_file, cache_atlas_dir
from planner.robot.model import RobotModel, robot_to_dict
from planner.sweep.node import DISTANCE, MARGIN, NodeSpec, solve_node

NODE_FORMAT = 1


@dataclass(frozen=True)
class Grid:
    """The boundaries of an atlas: every (height, width) pair."""

    heights: tuple[float, ...]  # m, the safety boundary's top, increasing
    widths: tuple[float, ...]  # m, the boundary's width, increasing

    @classmethod
    def spaced(cls, h: tuple[float, float, float], w: tuple[float, float, float]) -> Grid:
        """From (first, last, step) in height and in width (m)."""

        def axis(a: float, b: float, step: float) -> tuple[float, ...]:
            n = round((b - a) / step)
            return tuple(round(a + k * step, 6) for k in range(n + 1))

        return cls(axis(*h), axis(*w))

    def key(self) -> str:
        text = json.dumps([self.heights, self.widths])
        return hashlib.sha256(text.encode()).hexdigest()[:10]


# The built-in robots' grid: obstacles 1-33 cm high and 2-34 cm wide with 3 cm margins
# (bench/grid.py's 2-30 x 2-30 cm and the edge of what HRP-2 steps over), every 2 cm of
# both: 17 x 17 = 289 nodes. At 4 cm of width (153 nodes) 30 of 48 obstacles between
# nodes took no Ipopt iteration but 15 took 5-10 (joint ranges 2-6 deg out at the blended
# start: the corrections are not linear in the width over 4 cm) and one failed.
DEFAULT_GRID = Grid.spaced((0.04, 0.36, 0.02), (0.08, 0.40, 0.02))


@dataclass(frozen=True)
class Build:
    """One atlas build: what it plans and where its node files go."""

    robot: Any  # the requests' robot: a built-in name, or the contract's model (a dict)
    model: RobotModel
    grid: Grid
    directory: Path  # the node files
    distance: float = DISTANCE

    @property
    def digest(self) -> str:
        return robot_digest(self.model)

    def specs(self) -> list[tuple[int, int, NodeSpec]]:
        return [
            (i, j, NodeSpec(self.robot, h, w, self.distance))
            for i, h in enumerate(self.grid.heights)
            for j, w in enumerate(self.grid.widths)
        ]

    def node_file(self, i: int, j: int) -> Path:
        return self.directory / f"node-{i:03d}-{j:03d}.npz"

    def done(self, i: int, j: int) -> Node | None:
        """The node's file, if it holds this build's node."""
        path = self.node_file(i, j)
        if not path.is_file():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(bytes(z["meta"]).decode())
                ok = (
                    meta.get("format") == NODE_FORMAT
                    and meta.get("digest") == self.digest
                    and meta.get("version") == versions()["stepover"]
                    and meta.get("distance") == self.distance
                )
                return unpack_node(meta["node"], z) if ok else None
        except (OSError, KeyError, ValueError, TypeError):
            return None

    def todo(self) -> list[tuple[int, int, NodeSpec]]:
        """The nodes without a valid file, in grid order."""
        return [(i, j, s) for i, j, s in self.specs() if self.done(i, j) is None]


def build_for(
    robot: str | dict[str, Any], grid: Grid = DEFAULT_GRID, directory: Path | None = None
) -> Build:
    """The build of ``robot``'s atlas over ``grid`` (its node files under the cache's
    ``atlas/`` by default, one directory per robot model and grid)."""
    req = PlanRequest.model_validate(
        {"robot": robot, "obstacle": {"height": 0.1, "width": 0.1, "distance": 1.0}}
    )
    model = resolve_robot(req.robot)
    to_problem(req)  # a robot the planner cannot plan for is refused before the sweep
    given: Any = robot if isinstance(robot, str) else robot_to_dict(model)
    name = model.name
    d = directory or cache_atlas_dir() / f"build-{name}-{robot_digest(model)[:12]}-{grid.key()}"
    return Build(given, model, grid, d)


def node_payload(build: Build, i: int, j: int, node: Node) -> tuple[dict[str, Any], dict]:
    """A node file's meta and arrays."""
    arrays: dict[str, np.ndarray] = {}
    meta = {
        "format": NODE_FORMAT,
        "digest": build.digest,
        "version": versions()["stepover"],
        "distance": build.distance,
        "node": pack_node(i, j, node, arrays),
    }
    return meta, arrays


def write_node(build: Build, i: int, j: int, node: Node) -> None:
    meta, arrays = node_payload(build, i, j, node)
    write_npz(build.node_file(i, j), meta, arrays)


Progress = Callable[[int, int], None]  # (nodes done, nodes in all)


def sweep_serial(build: Build, todo: Iterable[tuple[int, int, NodeSpec]], tick: Progress) -> None:
    """Each node in turn, in this process."""
    todo = list(todo)
    total = len(build.specs())
    done = total - len(todo)
    for i, j, spec in todo:
        write_node(build, i, j, solve_node(spec))
        done += 1
        tick(done, total)


def assemble(build: Build) -> Atlas:
    """The atlas from the build's node files (every node must have one)."""
    nodes = {}
    for i, j, _ in build.specs():
        node = build.done(i, j)
        if node is None:
            raise RuntimeError(f"node {i}, {j} has no file: the sweep is not finished")
        nodes[(i, j)] = node
    from planner.problem import StepTimes

    return Atlas(
        build.model.name,
        build.digest,
        versions()["stepover"],
        0.005,
        StepTimes().over_single,
        build.distance,
        np.asarray(build.grid.heights),
        np.asarray(build.grid.widths),
        nodes,
    )


def has_dask() -> bool:
    import importlib.util

    return importlib.util.find_spec("distributed") is not None


def build_atlas(
    build: Build,
    out: Path | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    tick: Progress | None = None,
    distributed: bool = False,
) -> tuple[Atlas, Path, int, float]:
    """Sweep the nodes not yet done (serially with one worker and no scheduler, else on
    Dask: planner.sweep.distributed; ``distributed``: on Dask even with one worker, where
    it is installed: the service's sweeps, out of its own process), then write the atlas;
    the atlas, its file, its size in bytes and the sweep's wall time (s)."""
    t0 = time.perf_counter()
    todo = build.todo()
    tick = tick or (lambda done, total: None)
    if todo and (workers > 1 or scheduler or (distributed and has_dask())):
        from planner.sweep.distributed import sweep_dask

        def done(i: int, j: int, node: Node) -> None:
            write_node(build, i, j, node)

        total = len(build.specs())
        sweep_dask(todo, done, tick, total, workers, scheduler, build.digest[:8])
    elif todo:
        sweep_serial(build, todo, tick)
    atlas = assemble(build)
    path = out or atlas_file(build.model.name)
    size = save(atlas, path)
    return atlas, path, size, time.perf_counter() - t0


__all__ = ["DEFAULT_GRID", "MARGIN", "Build", "Grid", "build_atlas", "build_for"]
