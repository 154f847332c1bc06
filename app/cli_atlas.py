"""``stepover atlas build`` and ``stepover envelope``: a robot's atlas of solved problems
and what it steps over (planner.memory, planner.sweep).

    stepover atlas build --robot NAME [--robot-model MODEL.json] [--workers N]
                         [--scheduler tcp://HOST:PORT] [--output PATH] [--grid H0:H1:DH,W0:W1:DW]
    stepover envelope --robot NAME [--horizontal M] [--vertical M] [--format json|png|svg] [-o F]

``atlas build`` sweeps the grid on Dask distributed (a LocalCluster of ``--workers``
processes, by default one per CPU; ``--workers 1`` in this process; ``--scheduler`` a
running cluster), resumable: run it again after a stop and it plans only what is left.
The atlas goes to the disk cache (``atlas/atlas-NAME.npz`` under STEPOVER_CACHE_DIR),
where the planner and the service find it, or to ``--output``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

EXIT_OK, EXIT_BAD_INPUT = 0, 2


def _grid(text: str | None):  # -> planner.sweep.build.Grid
    from planner.sweep.build import DEFAULT_GRID, Grid

    if not text:
        return DEFAULT_GRID
    try:
        h, w = (tuple(float(v) for v in part.split(":")) for part in text.split(","))
        if len(h) != 3 or len(w) != 3 or min(h[2], w[2]) <= 0 or h[1] < h[0] or w[1] < w[0]:
            raise ValueError
    except ValueError:
        raise SystemExit(f"stepover: --grid {text!r}: give H0:H1:DH,W0:W1:DW in m") from None
    return Grid.spaced(h, w)  # type: ignore[arg-type]


class Bar:
    """One line on stderr: nodes done, elapsed, and the time left at this pace."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.first: tuple[int, float] | None = None

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter() - self.t0
        if self.first is None:
            self.first = (done - 1, 0.0)
        d0, t0 = self.first
        rate = (now - t0) / max(done - d0, 1)
        left = rate * (total - done)
        filled = round(30 * done / max(total, 1))
        sys.stderr.write(
            f"\r[{'#' * filled}{'.' * (30 - filled)}] {done}/{total} nodes, "
            f"{now:.0f} s, about {left:.0f} s left "
        )
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _robot_arg(args: argparse.Namespace) -> str | dict:
    if args.robot_model:
        with open(args.robot_model, encoding="utf-8") as f:
            return json.load(f)
    return args.robot


def _build(args: argparse.Namespace) -> int:
    import planner
    from planner.errors import Problem
    from planner.memory.atlas import describe
    from planner.robot.model import RobotModelError
    from planner.sweep.build import build_atlas, build_for

    try:
        build = build_for(_robot_arg(args), _grid(args.grid))
    except (OSError, json.JSONDecodeError) as exc:
        print(f"stepover: cannot read {args.robot_model}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Problem as p:
        sys.stderr.buffer.write(planner.dumps(p.document()) + b"\n")
        return EXIT_BAD_INPUT
    except (RobotModelError, ValueError) as exc:
        print(f"stepover: invalid robot: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    workers = args.workers or os.cpu_count() or 1
    left = len(build.todo())
    print(
        f"stepover: {build.model.name}: {len(build.specs())} nodes, {left} to plan "
        f"({build.directory})",
        file=sys.stderr,
    )
    out = Path(args.output) if args.output else None
    try:
        atlas, path, size, wall = build_atlas(build, out, workers, args.scheduler, Bar())
    except RuntimeError as exc:  # the sweep extra missing (planner.sweep.distributed)
        print(f"stepover: {exc} (or --workers 1: in this process)", file=sys.stderr)
        return EXIT_BAD_INPUT
    summary = {**describe(atlas), "file": str(path), "bytes": size, "sweep_s": round(wall, 1)}
    sys.stdout.write(json.dumps(summary) + "\n")
    return EXIT_OK


def _envelope(args: argparse.Namespace) -> int:
    from planner.memory.envelope import envelope, figure
    from planner.memory.store import NoAtlas, builtin_atlas

    try:
        atlas = builtin_atlas(args.robot)
    except NoAtlas as exc:
        print(f"stepover: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    env = envelope(atlas, args.horizontal, args.vertical)
    body = (
        json.dumps(env.document(), indent=1).encode() + b"\n"
        if args.format == "json"
        else figure(env, args.format)
    )
    if args.output:
        Path(args.output).write_bytes(body)
    else:
        sys.stdout.buffer.write(body)
    return EXIT_OK


def add_parsers(sub: argparse._SubParsersAction) -> None:
    atlas = sub.add_parser("atlas", help="a robot's atlas of solved problems (warm starts)")
    asub = atlas.add_subparsers(dest="atlas_command", required=True)
    b = asub.add_parser("build", help="sweep the grid on Dask and write the robot's atlas")
    b.add_argument("--robot", default="hrp2", help="built-in robot name (default hrp2)")
    b.add_argument("--robot-model", metavar="MODEL.json", help="the contract's robot model instead")
    b.add_argument(
        "--workers", type=int, default=None, help="LocalCluster processes (default: one per CPU)"
    )
    b.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="a running Dask scheduler")
    b.add_argument("--output", "-o", metavar="PATH", help="atlas file (default: the cache's)")
    b.add_argument("--grid", metavar="H0:H1:DH,W0:W1:DW", help="boundary heights and widths, m")
    b.set_defaults(run=_build)

    e = sub.add_parser("envelope", help="what a robot steps over, from its atlas")
    e.add_argument("--robot", default="hrp2", help="built-in robot name (default hrp2)")
    e.add_argument("--horizontal", type=float, default=0.03, help="margin each side, m")
    e.add_argument("--vertical", type=float, default=0.03, help="margin on top, m")
    e.add_argument("--format", choices=["json", "png", "svg"], default="json")
    e.add_argument("--output", "-o", metavar="PATH", help="file (default: stdout)")
    e.set_defaults(run=_envelope)
