"""Where a robot's atlas is found: the package's own (built-in robots, ``planner/data``)
and those ``stepover atlas build`` wrote to the disk cache (``atlas/`` in
:func:`planner.cache.cache_dir`), the cache's first; each file read once per process
(keyed by its path, size and modification time). An atlas serves a request only for the
robot model it was built for (its digest), the sample time and the crossing steps' timing
(:meth:`planner.memory.atlas.Atlas.serves`); an unreadable file is skipped, never trusted.
"""

from __future__ import annotations

import functools
import logging
from pathlib import Path

from planner.cache import cache_dir
from planner.memory.atlas import Atlas, AtlasError, load
from planner.robot.model import RobotModel

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "data"
log = logging.getLogger(__name__)


def cache_atlas_dir() -> Path:
    """The cache's directory of built atlases (not created here)."""
    return cache_dir() / "atlas"


def atlas_file(name: str, directory: Path | None = None) -> Path:
    """The file an atlas of robot ``name`` is written to (default: the cache's)."""
    return (directory or cache_atlas_dir()) / f"atlas-{name}.npz"


def candidates() -> list[Path]:
    """Every atlas file, the cache's first."""
    out: list[Path] = []
    for d in (cache_atlas_dir(), PACKAGE_DIR):
        if d.is_dir():
            out += sorted(d.glob("atlas-*.npz"))
    return out


@functools.lru_cache(maxsize=16)
def _read(path: str, size: int, mtime: float) -> Atlas | None:
    try:
        return load(Path(path))
    except AtlasError as exc:
        log.warning("atlas skipped: %s", exc)
        return None


def read(path: Path) -> Atlas | None:
    """The atlas in ``path``, read once per process; None when it is not one."""
    try:
        st = path.stat()
    except OSError:
        return None
    return _read(str(path), st.st_size, st.st_mtime)


def atlas_for(robot: RobotModel, sample_time: float, over_single: float) -> Atlas | None:
    """The first atlas that serves this robot model, sample time and timing, or None."""
    for path in candidates():
        atlas = read(path)
        if atlas is not None and atlas.serves(robot, sample_time, over_single):
            return atlas
    return None


class NoAtlas(LookupError):
    """No atlas for this robot: an unknown robot, or none built (the message says which)."""


def builtin_atlas(name: str) -> Atlas:
    """The atlas of the built-in robot ``name`` at the default sample time and timing."""
    from planner.problem import StepTimes
    from planner.robot.builtin import builtin_names, builtin_robots, unavailable_builtins

    if name in unavailable_builtins() or name not in builtin_names():
        raise NoAtlas(f"no built-in robot {name!r} in this install")
    atlas = atlas_for(builtin_robots()[name], 0.005, StepTimes().over_single)
    if atlas is None:
        raise NoAtlas(f"no atlas of {name!r} for this version: stepover atlas build --robot {name}")
    return atlas
