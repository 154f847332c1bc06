"""What a robot steps over: its envelope, answered from its atlas in milliseconds.

An atlas node is a safety boundary (planner.memory.atlas), so with margins ``h`` (each
side) and ``v`` (on top) the node (H, W) is the obstacle of height H − v and width
W − 2h: one atlas answers every margin. For each obstacle width, the envelope gives the
largest height the robot steps over executably (the full planner's answer at that node:
every limit kept, at every sample, in 3-D) and, for each refused cell, the limit that
stops it (planner.memory.limits). Between nodes it says nothing: a request there is
planned as any other. The nodes' obstacles stand at the atlas's distance; nearer, the
straddle may be refused as too close (§IV.A).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from planner.memory.atlas import Atlas

EXECUTABLE = ("chain", "optimised")


@dataclass(frozen=True)
class Cell:
    height: float  # m, the obstacle's
    width: float  # m
    status: str  # chain, optimised or refused (planner.memory.atlas.Node.status)
    limit: str | None  # refused: the limit that stops it
    reason: str | None  # refused: the refusal's detail


@dataclass(frozen=True)
class Column:
    width: float  # m, the obstacle's
    max_height: float | None  # m, the tallest executable cell (None: none)
    limit_above: str | None  # the limit of the first refused cell above it


@dataclass(frozen=True)
class Envelope:
    robot: str
    horizontal: float  # m, the margins it is answered for
    vertical: float  # m
    distance: float  # m, where the atlas's obstacles stand
    columns: tuple[Column, ...]
    cells: tuple[Cell, ...]
    version: str  # the package version that built the atlas

    def document(self) -> dict[str, Any]:
        """The JSON answer (``GET /v1/robots/{name}/envelope``, ``stepover envelope``)."""
        return {
            "robot": self.robot,
            "safety_margin": {"horizontal": self.horizontal, "vertical": self.vertical},
            "distance": self.distance,
            "atlas_version": self.version,
            "widths": [
                {"width": c.width, "max_height": c.max_height, "limit_above": c.limit_above}
                for c in self.columns
            ],
            "cells": [
                {
                    "height": c.height,
                    "width": c.width,
                    "status": c.status,
                    **({"limit": c.limit, "reason": c.reason} if c.status == "refused" else {}),
                }
                for c in self.cells
            ],
        }


def envelope(atlas: Atlas, horizontal: float, vertical: float) -> Envelope:
    """The envelope for these margins (m); the cells whose obstacle has no height or no
    width with them are left out."""
    cells, columns = [], []
    for j, W in enumerate(atlas.widths):
        width = round(float(W) - 2 * horizontal, 6)
        if width <= 0:
            continue
        col = []
        for i, H in enumerate(atlas.heights):
            height = round(float(H) - vertical, 6)
            n = atlas.node(i, j)
            if height <= 0 or n is None:
                continue
            col.append(Cell(height, width, n.status, n.limit, n.reason))
        ok = [c.height for c in col if c.status in EXECUTABLE]
        top = max(ok) if ok else None
        above = next(
            (c.limit for c in col if c.status == "refused" and (top is None or c.height > top)),
            None,
        )
        columns.append(Column(width, top, above))
        cells += col
    return Envelope(
        atlas.robot,
        horizontal,
        vertical,
        atlas.distance,
        tuple(columns),
        tuple(cells),
        atlas.version,
    )


def figure(env: Envelope, fmt: str) -> bytes:
    """The envelope drawn (``png`` or ``svg``): the cells by answer, the refused ones by
    the limit that stops them, and the largest executable height per width."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5.0), dpi=100)
    try:
        limits = sorted({c.limit or "other" for c in env.cells if c.status == "refused"})
        marks = {"chain": ("o", "#2e7d32"), "optimised": ("s", "#1565c0")}
        for status, (m, colour) in marks.items():
            pts = [(c.width, c.height) for c in env.cells if c.status == status]
            if pts:
                xs, ys = zip(*pts, strict=True)
                label = "the chain alone" if status == "chain" else "the second stage"
                ax.scatter(xs, ys, marker=m, color=colour, s=40, label=f"executable: {label}")
        cmap = plt.get_cmap("tab10")
        for k, lim in enumerate(limits):
            pts = [
                (c.width, c.height)
                for c in env.cells
                if c.status == "refused" and (c.limit or "other") == lim
            ]
            xs, ys = zip(*pts, strict=True)
            ax.scatter(xs, ys, marker="x", color=cmap(k % 10), s=40, label=f"refused: {lim}")
        line = [(c.width, c.max_height) for c in env.columns if c.max_height is not None]
        if line:
            xs, ys = zip(*line, strict=True)
            ax.plot(xs, ys, "-", color="black", lw=1.5, label="largest executable height")
        ax.set_xlabel("obstacle width (m)")
        ax.set_ylabel("obstacle height (m)")
        ax.set_title(
            f"{env.robot}: what it steps over (margins {env.horizontal:g} m / "
            f"{env.vertical:g} m, {env.distance:g} m ahead)"
        )
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        fig.tight_layout()
        buf = io.BytesIO()
        # svg: no date in the file, so the same envelope gives the same bytes
        meta = {"Date": None} if fmt == "svg" else {}
        fig.savefig(buf, format=fmt, metadata=meta)
        return buf.getvalue()
    finally:
        plt.close(fig)
