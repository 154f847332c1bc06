"""The atlas: a robot's solved second-stage problems over a grid of safety boundaries.

A memory of motion (Lembono et al., ICRA 2020 and RA-L 2020: a library of solved
trajectory-optimisation problems used as warm starts). Each node is one obstacle size,
indexed by its safety boundary (the obstacle grown by its margins: its top height and its
width), which serves every margin at once: the straddle (§IV.A), the footholds and every
check see the obstacle only through that boundary. A node holds what the full planner
answered there (the chain alone, the second stage, or a refusal and the limit that stops
it) and, where it is executable, the second stage's solution from the *atlas start*
(:func:`planner.pipeline.warm.atlas_start`: the first loop's hip with the low crossing
swings, cheap to compute for any request): the correction spline's coefficients on that
start and Ipopt's multipliers. A correction is a change of the motion in the window
around the crossing (planner.optimisation.grid), so it carries over to another distance
to the obstacle, and between neighbouring boundaries it varies smoothly enough to
interpolate (:meth:`Atlas.hint`).

Stored as one NumPy ``.npz`` (float32 solutions, compressed) with the package's version,
the robot model's digest and the grid; a request of another robot model, sample time or
step timing never uses it (:meth:`Atlas.serves`).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner.optimisation.solve import Solution
from planner.robot.model import RobotModel, robot_to_dict

FORMAT = 1  # the file's layout; another is rebuilt, never read
STATUSES = ("chain", "optimised", "refused")


def robot_digest(robot: RobotModel) -> str:
    """sha256 of the robot model's JSON form (the contract's): the atlas serves it alone."""
    text = json.dumps(robot_to_dict(robot), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class Attempt:
    """The straddle and timing a node's plan used (planner.pipeline.attempts.Attempt)."""

    knee: float  # rad
    tolerance: float  # m
    over_single: float | None  # s; None: the request's own timing


@dataclass(frozen=True)
class Node:
    """One boundary's answer."""

    height: float  # m, the safety boundary's top (obstacle height + vertical margin)
    width: float  # m, the boundary's width (obstacle width + both horizontal margins)
    status: str  # "chain" (the chain alone passes), "optimised" (the second stage), "refused"
    limit: str | None = None  # refused: the limit that stops it (planner.memory.limits)
    reason: str | None = None  # refused: the refusal's detail
    attempt: Attempt | None = None  # executable: the straddle and timing used
    iterations: int = 0  # the full plan's Ipopt iterations (0: the chain alone)
    solution: Solution | None = None  # the solve from the atlas start (None: no warm start)
    free: int = 0  # the solution's free control points (the rest of x is lifted from them)


@dataclass(frozen=True)
class Hint:
    """A warm start for one request, interpolated from its cell's solved corners."""

    attempt: Attempt
    solution: Solution
    corners: tuple[tuple[float, float, float], ...]  # (height m, width m, weight) used
    chain_first: bool  # every corner is answered by the chain alone: try it first


@dataclass(frozen=True)
class Atlas:
    """A robot's grid of answered boundaries (see the module docstring)."""

    robot: str  # the robot's name
    digest: str  # robot_digest of the model it was built for
    version: str  # the package version that built it
    sample_time: float  # s
    over_single: float  # s, the crossing steps' single support of its requests
    distance: float  # m, where its nodes' obstacles stand
    heights: np.ndarray  # m, the boundary tops of the grid, increasing
    widths: np.ndarray  # m, the boundary widths, increasing
    nodes: dict[tuple[int, int], Node] = field(default_factory=dict)  # (i height, j width)

    def serves(self, robot: RobotModel, sample_time: float, over_single: float) -> bool:
        return (
            robot_digest(robot) == self.digest
            and math.isclose(sample_time, self.sample_time)
            and math.isclose(over_single, self.over_single)
        )

    def node(self, i: int, j: int) -> Node | None:
        return self.nodes.get((i, j))

    def cell(self, height: float, width: float) -> list[tuple[int, int, float]] | None:
        """The corners of the grid cell holding (height, width) with their bilinear
        weights; None outside the grid."""
        h, w = self.heights, self.widths
        if not (h[0] - 1e-9 <= height <= h[-1] + 1e-9 and w[0] - 1e-9 <= width <= w[-1] + 1e-9):
            return None
        i = int(np.clip(np.searchsorted(h, height, side="right") - 1, 0, max(h.size - 2, 0)))
        j = int(np.clip(np.searchsorted(w, width, side="right") - 1, 0, max(w.size - 2, 0)))
        a = 0.0 if h.size < 2 else float(np.clip((height - h[i]) / (h[i + 1] - h[i]), 0, 1))
        b = 0.0 if w.size < 2 else float(np.clip((width - w[j]) / (w[j + 1] - w[j]), 0, 1))
        out = []
        for di, wa in ((0, 1 - a), (1, a)):
            for dj, wb in ((0, 1 - b), (1, b)):
                if i + di < h.size and j + dj < w.size:
                    out.append((i + di, j + dj, wa * wb))
        return out

    def hints(self, height: float, width: float) -> list[Hint]:
        """The warm starts for a boundary, one per straddle its cell's solved corners used,
        the one holding most of the bilinear weight first. Each blends its cell's four
        corners by their bilinear weights: a corner solved on that straddle as it is, one
        that is not (refused, or on another straddle) extrapolated linearly from the two
        solved nodes in line beyond it, in height or else in width (:meth:`_beyond`), or
        left out (the others' weights renormalised). Empty outside the grid or where no
        corner has a solution. A request tries them in turn: between nodes planned on the
        45 deg straddle the boundary's own may be refused (§IV.A)."""
        cell = self.cell(height, width)
        if cell is None:
            return []
        found = [(i, j, wt, self.nodes.get((i, j))) for i, j, wt in cell]
        chain_first = all(n is not None and n.status == "chain" for *_, n in found)
        by: dict[Attempt, float] = {}
        for _, _, wt, n in found:
            if n is not None and n.solution is not None and n.attempt is not None:
                by[n.attempt] = by.get(n.attempt, 0.0) + wt + 1e-12
        i0, j0 = min(c[0] for c in found), min(c[1] for c in found)
        out = []
        for attempt in sorted(by, key=lambda a: -by[a]):
            parts: list[tuple[int, int, Solution, float]] = []
            for i, j, wt, _ in found:
                sol = self._solved(i, j, attempt) or self._beyond(i, j, i0, j0, attempt)
                if sol is not None:
                    parts.append((i, j, sol, wt + 1e-12))
            total = sum(p[3] for p in parts)

            def blend(key: str, parts: list = parts, total: float = total) -> np.ndarray:
                return np.sum([w / total * getattr(s, key) for _, _, s, w in parts], axis=0)

            corners = tuple(
                (float(self.heights[i]), float(self.widths[j]), round(w / total, 6))
                for i, j, _, w in parts
            )
            sol = Solution(blend("x"), blend("lam_g"), blend("lam_x"))
            out.append(Hint(attempt, sol, corners, chain_first))
        return out

    def _solved(self, i: int, j: int, attempt: Attempt) -> Solution | None:
        n = self.nodes.get((i, j))
        if n is None or n.solution is None or n.attempt != attempt:
            return None
        return Solution(n.solution.x.astype(float), n.solution.lam_g, n.solution.lam_x)

    def _beyond(self, i: int, j: int, i0: int, j0: int, attempt: Attempt) -> Solution | None:
        """The corner (i, j) of the cell at (i0, j0) extrapolated from the two nodes in line
        with it across the cell and beyond, 2 x(near) - x(far), in height first; the near
        node's multipliers. On 7 obstacles whose cells had one or two solved corners (6-11
        Ipopt iterations, 0.6-1.1 s) 5 then took none (0.19-0.23 s)."""
        for near in ((i0 + (i == i0), j), (i, j0 + (j == j0))):
            if near == (i, j):
                continue
            far = (2 * near[0] - i, 2 * near[1] - j)
            a, b = self._solved(*near, attempt), self._solved(*far, attempt)
            if a is not None and b is not None:
                return Solution(2.0 * a.x - b.x, a.lam_g, a.lam_x)
        return None

    def hint(self, height: float, width: float) -> Hint | None:
        """The first of :meth:`hints`, or None."""
        found = self.hints(height, width)
        return found[0] if found else None


# Multipliers below this (in magnitude) are stored as 0: the rows far from their bounds,
# two thirds of them, whose multipliers a warm start barely needs (the paper's case's
# neighbours gave 0 Ipopt iterations with all of them, and with none).
MULTIPLIER_FLOOR = 1.0


def pack_multipliers(lam: np.ndarray) -> np.ndarray:
    """float16 of sign(λ) log(1 + |λ|) (the multipliers span 1e-3 .. 3e5), 0 below
    MULTIPLIER_FLOOR: a warm start's, to a few parts in a thousand."""
    lam = np.asarray(lam, dtype=float)
    q = np.sign(lam) * np.log1p(np.abs(lam))
    return np.where(np.abs(lam) >= MULTIPLIER_FLOOR, q, 0.0).astype(np.float16)


def unpack_multipliers(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return np.sign(q) * np.expm1(np.abs(q))


def pack_node(i: int, j: int, n: Node, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """A node's JSON part; its arrays go into ``arrays`` (keys with its indices)."""
    a = n.attempt
    if n.solution is not None:
        arrays[f"x_{i}_{j}"] = n.solution.x[: n.free].astype(np.float32)
        arrays[f"lam_{i}_{j}"] = pack_multipliers(n.solution.lam_g)
    return {
        "i": i,
        "j": j,
        "height": n.height,
        "width": n.width,
        "status": n.status,
        "limit": n.limit,
        "reason": n.reason,
        "attempt": None if a is None else [a.knee, a.tolerance, a.over_single],
        "iterations": n.iterations,
        "solved": n.solution is not None,
        "free": n.free,
    }


def unpack_node(d: dict[str, Any], z: Any) -> Node:
    """The node of a JSON part and the file's arrays ``z``."""
    i, j = d["i"], d["j"]
    sol = None
    if d["solved"]:
        lam = unpack_multipliers(z[f"lam_{i}_{j}"])
        sol = Solution(z[f"x_{i}_{j}"].astype(float), lam, np.zeros(0))
    a = d["attempt"]
    return Node(
        d["height"],
        d["width"],
        d["status"],
        d["limit"],
        d["reason"],
        None if a is None else Attempt(*a),
        d["iterations"],
        sol,
        d["free"],
    )


def write_npz(path: Path, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> int:
    """Compressed .npz with ``meta`` as JSON bytes, written whole or not at all (a
    temporary name renamed over the final one); its size in bytes."""
    arrays = {**arrays, "meta": np.frombuffer(json.dumps(meta, sort_keys=True).encode(), "u1")}
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(buf.getvalue())
    tmp.replace(path)
    return len(buf.getvalue())


def save(atlas: Atlas, path: Path) -> int:
    """Write the atlas as one compressed .npz; its size in bytes."""
    arrays: dict[str, np.ndarray] = {
        "heights": np.asarray(atlas.heights, dtype=float),
        "widths": np.asarray(atlas.widths, dtype=float),
    }
    nodes = [pack_node(i, j, n, arrays) for (i, j), n in sorted(atlas.nodes.items())]
    meta = {
        "format": FORMAT,
        "robot": atlas.robot,
        "digest": atlas.digest,
        "version": atlas.version,
        "sample_time": atlas.sample_time,
        "over_single": atlas.over_single,
        "distance": atlas.distance,
        "nodes": nodes,
    }
    return write_npz(path, meta, arrays)


class AtlasError(ValueError):
    """A file that is no atlas of this format."""


def load(path: Path) -> Atlas:
    """The atlas in ``path`` (AtlasError: not one of this format)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(bytes(z["meta"]).decode())
            if meta.get("format") != FORMAT:
                raise AtlasError(f"{path}: atlas format {meta.get('format')}, not {FORMAT}")
            nodes = {(d["i"], d["j"]): unpack_node(d, z) for d in meta["nodes"]}
            return Atlas(
                meta["robot"],
                meta["digest"],
                meta["version"],
                meta["sample_time"],
                meta["over_single"],
                meta["distance"],
                np.asarray(z["heights"]),
                np.asarray(z["widths"]),
                nodes,
            )
    except AtlasError:
        raise
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise AtlasError(f"{path}: not an atlas ({exc})") from None


def describe(atlas: Atlas) -> dict[str, Any]:
    """A short summary: the grid and how many nodes of each kind."""
    counts = {s: sum(n.status == s for n in atlas.nodes.values()) for s in STATUSES}
    return {
        "robot": atlas.robot,
        "version": atlas.version,
        "heights": [round(float(v), 6) for v in atlas.heights],
        "widths": [round(float(v), 6) for v in atlas.widths],
        "nodes": len(atlas.nodes),
        "warm_starts": sum(n.solution is not None for n in atlas.nodes.values()),
        **counts,
    }
