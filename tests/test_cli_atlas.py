"""``stepover atlas build`` and ``stepover envelope`` (app.cli_atlas, issue 28)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from app.cli import main
from planner.memory.atlas import load


def run_cli(capsysbinary: Any, *args: str) -> tuple[int, bytes, bytes]:
    code = main(list(args))
    out, err = capsysbinary.readouterr()
    return code, out, err


def test_envelope_prints_the_envelope_document(capsysbinary) -> None:
    code, out, _ = run_cli(capsysbinary, "envelope", "--robot", "hrp2", "--vertical", "0.05")
    assert code == 0
    doc = json.loads(out)
    assert doc["robot"] == "hrp2" and doc["safety_margin"]["vertical"] == 0.05
    assert any(c["max_height"] for c in doc["widths"])


def test_envelope_draws_to_a_file(capsysbinary, tmp_path: Path) -> None:
    out = tmp_path / "env.svg"
    code, _, _ = run_cli(capsysbinary, "envelope", "--format", "svg", "-o", str(out))
    assert code == 0 and out.read_bytes().startswith(b"<?xml")


def test_envelope_of_an_unknown_robot_exits_2(capsysbinary) -> None:
    code, _, err = run_cli(capsysbinary, "envelope", "--robot", "nobody")
    assert code == 2 and b"nobody" in err


def test_atlas_build_writes_an_atlas_and_resumes(capsysbinary, tmp_path, monkeypatch) -> None:
    pytest.importorskip("distributed")
    monkeypatch.setenv("STEPOVER_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "a.npz"
    args = ("atlas", "build", "--workers", "1", "--grid", "0.23:0.73:0.5,0.11:0.11:0.04")
    code, stdout, err = run_cli(capsysbinary, *args, "-o", str(out))
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["nodes"] == 2 and summary["optimised"] == 1 and summary["refused"] == 1
    assert summary["bytes"] == out.stat().st_size and b"2/2 nodes" in err
    atlas = load(out)
    assert {n.status for n in atlas.nodes.values()} == {"optimised", "refused"}
    # again: nothing left to plan, the same atlas
    before = out.read_bytes()
    code, _, err = run_cli(capsysbinary, *args, "-o", str(out))
    assert code == 0 and b"0 to plan" in err and out.read_bytes() == before


@pytest.mark.parametrize("grid", ["0.2", "0.3:0.2:0.02,0.1:0.2:0.04", "a:b:c,d:e:f"])
def test_atlas_build_refuses_a_bad_grid(capsysbinary, grid) -> None:
    with pytest.raises(SystemExit, match="--grid"):
        main(["atlas", "build", "--grid", grid])


def test_atlas_build_refuses_a_bad_robot(capsysbinary, tmp_path) -> None:
    bad = tmp_path / "robot.json"
    bad.write_text(json.dumps({"name": "x"}))
    code, _, err = run_cli(capsysbinary, "atlas", "build", "--robot-model", str(bad))
    assert code == 2 and err


def test_atlas_build_without_the_sweep_extra_says_how_to_get_it(
    capsysbinary, tmp_path, monkeypatch
) -> None:
    import builtins

    real = builtins.__import__

    def no_dask(name, *args, **kwargs):
        if name.startswith(("dask", "distributed")):
            raise ImportError(name)
        return real(name, *args, **kwargs)

    monkeypatch.setenv("STEPOVER_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(builtins, "__import__", no_dask)
    code, _, err = run_cli(
        capsysbinary, "atlas", "build", "--workers", "2", "--grid", "0.75:0.75:0.02,0.12:0.12:0.04"
    )
    assert code == 2 and b"stepover[sweep]" in err and b"--workers 1" in err
