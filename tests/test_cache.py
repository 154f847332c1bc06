"""The disk cache (planner.cache): where it lives, an entry used only when its
manifest names this package, this CasADi, the same source and the payload's own digest, and
two processes filling one directory at once (one builds, the other waits and reads it;
a reader never sees half a file)."""

from __future__ import annotations

import json
import multiprocessing as mp
import time
from pathlib import Path

import pytest

from planner import cache
from planner.cache import Entry, locked


def _write(entry: Entry, data: bytes) -> None:
    tmp = entry.payload.with_name(".payload.tmp")
    tmp.write_bytes(data)
    entry.commit(tmp, {"builder": "test"})


def test_the_directory_follows_the_environment(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setenv("STEPOVER_CACHE_DIR", str(tmp_path / "here"))
    assert cache.cache_dir() == tmp_path / "here"
    monkeypatch.delenv("STEPOVER_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.cache_dir() == tmp_path / "xdg" / "stepover"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache.cache_dir() == tmp_path / "home" / ".cache" / "stepover"


def test_miss_then_hit(tmp_path: Path) -> None:
    entry = Entry(tmp_path / "thing.bin", "source-1")
    assert entry.why_not() == "missing"
    _write(entry, b"x" * 1000)
    assert entry.why_not() is None
    manifest = json.loads(entry.manifest.read_text())
    assert manifest["stepover"] == cache.versions()["stepover"]
    assert manifest["casadi"] == cache.versions()["casadi"]
    assert manifest["builder"] == "test"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_a_truncated_payload_is_not_trusted(tmp_path: Path) -> None:
    entry = Entry(tmp_path / "thing.bin", "source-1")
    _write(entry, b"x" * 1000)
    with entry.payload.open("r+b") as f:
        f.truncate(500)
    assert "does not match" in str(entry.why_not())


@pytest.mark.parametrize("key", ["stepover", "casadi", "source"])
def test_an_entry_of_another_version_or_source_is_not_trusted(tmp_path: Path, key: str) -> None:
    entry = Entry(tmp_path / "thing.bin", "source-1")
    _write(entry, b"x" * 1000)
    manifest = json.loads(entry.manifest.read_text())
    manifest[key] = "0.0-other"
    entry.manifest.write_text(json.dumps(manifest))
    assert entry.why_not() == f"{key} '0.0-other', not {entry.expected()[key]!r}"


def test_an_unreadable_manifest_is_not_trusted(tmp_path: Path) -> None:
    entry = Entry(tmp_path / "thing.bin", "source-1")
    _write(entry, b"x" * 1000)
    entry.manifest.write_text("{not json")
    assert entry.why_not() == "unreadable manifest"


def _fill(directory: str, log: str, delay: float) -> None:
    """What a process that needs the entry does: under the lock, build it when missing."""
    entry = Entry(Path(directory) / "thing.bin", "source-1")
    with locked(entry.payload.parent, entry.payload.name):
        if entry.why_not() is None:
            with open(log, "a") as f:
                f.write("read\n")
            return
        tmp = entry.payload.with_name(f".thing.{mp.current_process().pid}.tmp")
        with tmp.open("wb") as f:
            for _ in range(10):  # slowly, so that the other process arrives meanwhile
                f.write(b"y" * 100_000)
                f.flush()
                time.sleep(delay / 10)
        entry.commit(tmp, {})
        with open(log, "a") as f:
            f.write("built\n")


def test_two_processes_filling_one_directory(tmp_path: Path) -> None:
    log = tmp_path / "log.txt"
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_fill, args=(str(tmp_path), str(log), 1.0)) for _ in range(2)]
    for p in procs:
        p.start()
    seen = set()
    entry = Entry(tmp_path / "thing.bin", "source-1")
    while any(p.is_alive() for p in procs):
        seen.add(entry.why_not())  # a reader without the lock: all or nothing
        time.sleep(0.01)
    for p in procs:
        p.join()
        assert p.exitcode == 0
    assert sorted(log.read_text().split()) == ["built", "read"]
    assert seen <= {"missing", None}
    assert entry.why_not() is None and entry.payload.stat().st_size == 1_000_000
