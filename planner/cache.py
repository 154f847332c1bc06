"""The disk cache of what the planner builds once: one directory, files whole or absent.

Not a block of the paper: issue 26 ("start in seconds"). What is costly to build and
the same for every process is written here and loaded by every later process, so a
worker or the CLI does not pay for it again: the second stage's node functions compiled
to a shared library (:mod:`planner.optimisation.kernels`), and the built-in robots
reduced from their URDFs (:mod:`planner.robot.builtin`: no pinocchio in a worker).

- Where: ``STEPOVER_CACHE_DIR``, else ``$XDG_CACHE_HOME/stepover``, else
  ``~/.cache/stepover`` (the Docker image fills ``/opt/stepover-cache`` at build time).
- What an entry is: a payload file and a JSON manifest beside it naming the package and
  CasADi versions, the digest of what the payload was built from (its source) and the
  payload's own SHA-256. An entry is used only when all four match: a truncated file, a
  file of another version or of other sources is rebuilt, never trusted.
- Two processes filling one directory at once: an exclusive lock file (``fcntl.flock``)
  makes the second wait for the first and then read its entry; each file is written to a
  temporary name in the same directory and renamed over the final one (atomic on POSIX),
  so a reader never sees half a file even where locks do not hold (network file systems).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import importlib.metadata
import json
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ENV = "STEPOVER_CACHE_DIR"


def cache_dir() -> Path:
    """The cache directory (see the module docstring); not created here."""
    given = os.environ.get(ENV)
    if given:
        return Path(given)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "stepover"


def versions() -> dict[str, str]:
    """What an entry must have been built by: this package's and CasADi's versions (read
    from the installed distributions: CasADi itself is not imported here)."""
    out = {}
    for dist in ("stepover", "casadi"):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:  # a source tree not installed
            out[dist] = "0+unknown"
    return out


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclass(frozen=True)
class Entry:
    """One cache entry: ``payload`` and its manifest ``<payload>.json``."""

    payload: Path
    source: str  # digest of what the payload is built from

    @property
    def manifest(self) -> Path:
        return self.payload.with_name(self.payload.name + ".json")

    def expected(self) -> dict[str, str]:
        return {**versions(), "source": self.source}

    def why_not(self) -> str | None:
        """None when the entry can be used, else why not (for the log)."""
        if not self.payload.is_file() or not self.manifest.is_file():
            return "missing"
        try:
            found: dict[str, Any] = json.loads(self.manifest.read_text())
        except (OSError, ValueError):
            return "unreadable manifest"
        for key, want in self.expected().items():
            if found.get(key) != want:
                return f"{key} {found.get(key)!r}, not {want!r}"
        if found.get("sha256") != sha256(self.payload):
            return "payload does not match its manifest (truncated or changed)"
        return None

    def commit(self, written: Path, extra: dict[str, Any]) -> None:
        """Make the file ``written`` (in the cache directory) this entry's payload, then
        write its manifest; each by a rename, so readers see old or new, never half."""
        digest = sha256(written)
        os.replace(written, self.payload)
        write_atomic(self.manifest, json.dumps({**self.expected(), "sha256": digest, **extra}))

    def commit_text(self, text: str, extra: dict[str, Any]) -> None:
        """Make ``text`` this entry's payload (written whole first, then :meth:`commit`)."""
        fd, tmp = tempfile.mkstemp(dir=self.payload.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            f.write(text)
        self.commit(Path(tmp), extra)


def write_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def locked(directory: Path, name: str) -> Iterator[None]:
    """Hold the directory's lock for ``name`` (blocks while another process fills it)."""
    directory.mkdir(parents=True, exist_ok=True)
    with (directory / f".{name}.lock").open("a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
