"""The ``stepover`` command line, and the Dockerfile's start command.

The CLI must print what the API answers: the same plan document on stdout, and for bad input
exit status 2 with the API's problem document on stderr.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from plans import BIPED_LEGS as LEGS

from app.cli import main
from app.localserver import LocalServer, free_port
from app.main import create_app
from app.render import CSV_COLUMNS, LATERAL_CSV_COLUMNS
from app.settings import defaults

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # starlette's httpx2 nudge
    from fastapi.testclient import TestClient

ROOT = Path(__file__).resolve().parents[1]
PAPER = {"obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0}}
TALL = {"obstacle": {"height": 0.60, "width": 0.30, "distance": 1.0}}


def run_cli(capsysbinary: Any, *args: str) -> tuple[int, bytes, bytes]:
    code = main(list(args))
    out, err = capsysbinary.readouterr()
    return code, out, err


@pytest.fixture
def request_file(tmp_path: Path) -> Any:
    def write(body: Any, name: str = "req.json") -> str:
        p = tmp_path / name
        p.write_bytes(body if isinstance(body, bytes) else json.dumps(body).encode())
        return str(p)

    return write


@pytest.fixture(scope="module")
def api() -> Any:
    # No lifespan and so no pool: enough for answers that never reach the planner workers.
    return TestClient(create_app(defaults(workers=1)))


BAD = [
    b'{"obstacle": {"height": NaN, "width": 0.05, "distance": 1.0}}',
    b'{"obstacle": {"height": true, "width": 0.05, "distance": 1.0}}',
    b'{"obstacle": {"height": 0.2, "width": 0.05, "distance": 1.0}, "robot": "asimo"}',
    b'{"obstacle": {"height": 0.2}}',
    b"[]",
    b"",
]


@pytest.mark.parametrize("body", BAD)
def test_bad_input_exits_2_with_the_apis_problem(
    capsysbinary: Any, request_file: Any, api: Any, body: bytes
) -> None:
    for command, path in (("plan", "/v1/plan"), ("feasibility", "/v1/feasibility")):
        code, out, err = run_cli(capsysbinary, command, request_file(body))
        assert code == 2
        assert out == b""
        expected = api.post(path, content=body)
        assert expected.status_code == 422
        assert err.rstrip(b"\n") == expected.content


def test_infeasible_plan_exits_2_feasibility_exits_0(capsysbinary: Any, request_file: Any) -> None:
    path = request_file(TALL)
    code, out, err = run_cli(capsysbinary, "plan", path)
    assert code == 2 and out == b""
    problem = json.loads(err)
    assert problem["type"].endswith("/obstacle-infeasible") and problem["reason"]
    code, out, err = run_cli(capsysbinary, "feasibility", path)
    assert code == 0
    assert json.loads(out)["feasible"] is False


def test_plan_prints_the_plan_document(capsysbinary: Any, request_file: Any) -> None:
    code, out, err = run_cli(capsysbinary, "plan", "--no-timings", request_file(PAPER))
    assert code == 0, err.decode()
    doc = json.loads(out)
    assert doc["feasible"] is True and doc["diagnostics"]["timings_ms"] == {}
    code, csv, _ = run_cli(capsysbinary, "plan", "--format", "csv", request_file(PAPER))
    assert code == 0
    lines = csv.decode().splitlines()
    assert doc["plane"] == "3d"  # the default: the lateral columns too
    assert lines[0] == ",".join(n for n, _ in CSV_COLUMNS + LATERAL_CSV_COLUMNS)
    assert len(lines) - 1 == len(doc["trajectory"]["t"])


def test_unreadable_file_exits_2(capsysbinary: Any, tmp_path: Path) -> None:
    code, _out, err = run_cli(capsysbinary, "plan", str(tmp_path / "missing.json"))
    assert code == 2 and b"cannot read" in err


def test_console_script_reads_stdin() -> None:
    exe = Path(sys.executable).with_name("stepover")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "app.cli"]
    p = subprocess.run(
        [*cmd, "feasibility", "-"],
        input=json.dumps(PAPER).encode(),
        capture_output=True,
        timeout=120,
    )
    assert p.returncode == 0, p.stderr.decode()
    assert json.loads(p.stdout)["feasible"] is True
    p = subprocess.run([*cmd, "plan", "-"], input=b"{", capture_output=True, timeout=120)
    assert p.returncode == 2
    assert json.loads(p.stderr)["status"] == 422


# The Dockerfile ------------------------------------------------------------------------------
def _dockerfile() -> dict[str, Any]:
    text = (ROOT / "Dockerfile").read_text()
    joined = re.sub(r"\\\n", " ", text)  # line continuations
    lines = [ln.strip() for ln in joined.splitlines() if ln.strip() and not ln.startswith("#")]
    env: dict[str, str] = {}
    found: dict[str, Any] = {"env": env}
    for ln in lines:
        word, _, rest = ln.partition(" ")
        if word == "ENV":
            env.update(dict(re.findall(r"(\w+)=(\S+)", rest)))
        elif word == "CMD":
            found["cmd"] = json.loads(rest)
        elif word == "HEALTHCHECK":
            found["healthcheck"] = json.loads(rest.split(" CMD ", 1)[1])
        elif word in ("FROM", "USER"):
            found[word.lower()] = rest.strip()
        elif word == "RUN":
            found["run"] = found.get("run", "") + rest + "\n"
    return found


def test_dockerfile_shape() -> None:
    d = _dockerfile()
    assert d["from"] == "python:3.11-slim"
    assert d["user"] not in ("root", "0")
    assert d["cmd"] == ["stepover", "serve", "--host", "0.0.0.0", "--port", "8000"]
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        assert d["env"][var] == "1"
    assert d["healthcheck"][0] == "python" and "/healthz" in d["healthcheck"][-1]
    # The image compiles the second stage's node functions into its own cache at build
    # time (issue 26), so that a worker starts in seconds and needs no compiler.
    assert d["env"]["STEPOVER_CACHE_DIR"] == "/opt/stepover-cache"
    assert "kernels(); print(k.note); assert k.compiled" in d["run"]
    ignored = (ROOT / ".dockerignore").read_text().split()
    assert ".venv" in ignored and ".git" in ignored


def test_dockerfile_cmd_starts_the_service() -> None:
    """Run the image's CMD as it is, with only the host and port swapped (no Docker here)."""
    d = _dockerfile()
    port = free_port()
    cmd = list(d["cmd"])
    cmd[cmd.index("--host") + 1] = "127.0.0.1"
    cmd[cmd.index("--port") + 1] = str(port)
    exe = Path(sys.executable).with_name(cmd[0])
    resolved = str(exe) if exe.exists() else shutil.which(cmd[0])
    assert resolved, f"{cmd[0]} is not installed (pip install -e .)"
    cmd[0] = resolved
    # Settings only (the command stays as it is): one worker, no refinement solver build.
    env = {**d["env"], "STEPOVER_WORKERS": "1", "STEPOVER_WARM_REFINE": "false"}
    with LocalServer(env, command=cmd, port=port, wait_ready=False, cwd="/") as server:
        assert httpx.get(server.url + "/healthz", timeout=5).json() == {"status": "ok"}
        check = [sys.executable, *d["healthcheck"][1:]]
        check[-1] = check[-1].replace("8000", str(port))
        assert subprocess.run(check, timeout=30, env={**os.environ, **d["env"]}).returncode == 0


def test_plot_draws_a_plan_and_refuses_bad_input(tmp_path) -> None:
    """`stepover plot` writes a PNG (or SVG, or an animated GIF, by extension); an infeasible
    obstacle gives exit status 2 and the problem document on stderr, and writes nothing."""
    import subprocess
    import sys

    req = tmp_path / "req.json"
    req.write_text('{"obstacle": {"height": 0.02, "width": 0.05, "distance": 1.0}}')
    out = tmp_path / "plan.png"
    cmd = [sys.executable, "-m", "app.cli", "plot", str(req), "-o", str(out)]
    r = subprocess.run(cmd, capture_output=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    gif = tmp_path / "plan.gif"
    cmd = [sys.executable, "-m", "app.cli", "plot", str(req), "-o", str(gif)]
    r = subprocess.run(cmd, capture_output=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr
    assert gif.read_bytes()[:6] == b"GIF89a"
    bad = tmp_path / "bad.json"
    bad.write_text('{"obstacle": {"height": 0.6, "width": 0.05, "distance": 1.0}}')
    out2 = tmp_path / "no.svg"
    cmd = [sys.executable, "-m", "app.cli", "plot", str(bad), "-o", str(out2)]
    r = subprocess.run(cmd, capture_output=True, timeout=300, check=False)
    assert r.returncode == 2
    assert b"obstacle-infeasible" in r.stderr
    assert not out2.exists()


# --robot-urdf and `stepover robot` -----------------------------------------------------
BIPED_PATH = ROOT / "planner" / "data" / "biped.urdf"
BIPED_LEGS = {"legs": LEGS}


def _box_stl(path: Path, lo: tuple[float, ...], hi: tuple[float, ...]) -> None:
    """An ASCII STL of an axis-aligned box (12 triangles)."""
    import itertools

    c = [
        tuple(hi[i] if b[i] else lo[i] for i in range(3))
        for b in itertools.product((0, 1), repeat=3)
    ]
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6),
             (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]  # fmt: skip
    lines = ["solid box"]
    for f in faces:
        lines += ["facet normal 0 0 0", "outer loop"]
        lines += [f"vertex {c[i][0]} {c[i][1]} {c[i][2]}" for i in f]
        lines += ["endloop", "endfacet"]
    path.write_text("\n".join([*lines, "endsolid box", ""]))


def test_robot_prints_the_reduced_model(capsysbinary: Any, request_file: Any) -> None:
    from planner.robot.model import robot_to_dict
    from planner.robot.urdf import LegJoints, UrdfSpec, reduce_urdf

    code, out, err = run_cli(
        capsysbinary, "robot", str(BIPED_PATH), "--legs", request_file(BIPED_LEGS)
    )
    assert code == 0, err
    legs = {s: LegJoints(**v) for s, v in BIPED_LEGS["legs"].items()}
    expected = robot_to_dict(reduce_urdf(BIPED_PATH.read_text(), UrdfSpec(**legs), []))
    assert json.loads(out) == json.loads(json.dumps(expected))


def test_robot_urdf_option_plans_with_meshes_read_next_to_the_file(
    capsysbinary: Any, request_file: Any, tmp_path: Path
) -> None:
    # the biped with its foot boxes replaced by STL meshes of the same boxes
    (tmp_path / "meshes").mkdir()
    _box_stl(tmp_path / "meshes" / "foot.stl", (-0.08, -0.06, -0.08), (0.14, 0.06, -0.03))
    xml = re.sub(
        r'<origin xyz="0.03 0 -0.055"/><geometry><box size="0.22 0.12 0.05"/></geometry>',
        '<geometry><mesh filename="meshes/foot.stl"/></geometry>',
        BIPED_PATH.read_text(),
    )
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(xml)
    req = request_file({**PAPER, "obstacle": {"height": 0.05, "width": 0.05, "distance": 1.0},
                        "robot": BIPED_LEGS})  # fmt: skip
    code, out, err = run_cli(capsysbinary, "feasibility", req, "--robot-urdf", str(urdf))
    assert code == 0, err
    assert json.loads(out)["feasible"] is True
    code, out, err = run_cli(capsysbinary, "robot", str(urdf), "--legs", request_file(BIPED_LEGS))
    model = json.loads(out)
    foot = np.asarray(model["outlines"]["foot"])
    assert foot.min(axis=0) == pytest.approx((-0.08, -0.08)) and foot.max(axis=0) == pytest.approx(
        (0.14, -0.03)
    )
    # the mesh read from the file gives the sole's lateral extent too (the box is 0.12 wide)
    assert model["foot"] == {
        "heel": pytest.approx(0.08),
        "toe": pytest.approx(0.14),
        "inner": pytest.approx(0.06),
        "outer": pytest.approx(0.06),
    }
    # the same URDF sent in a request: the mesh is not read, the foot outline is missing
    body = {**PAPER, "robot": {**BIPED_LEGS, "urdf": xml}}
    code, out, err = run_cli(capsysbinary, "feasibility", request_file(body, "inline.json"))
    assert code == 2
    assert json.loads(err)["errors"][0]["loc"] == ["robot", "outlines", "foot"]


def test_robot_urdf_errors_are_problems(capsysbinary: Any, request_file: Any) -> None:
    req = request_file({**PAPER, "robot": BIPED_LEGS})
    code, out, err = run_cli(capsysbinary, "plan", req, "--robot-urdf", "/nonexistent.urdf")
    assert code == 2 and out == b""
    assert json.loads(err)["errors"][0]["loc"] == ["robot", "urdf"]
    bad = request_file({**PAPER, "robot": {"legs": {"left": {}}}}, "bad.json")
    code, out, err = run_cli(capsysbinary, "plan", bad, "--robot-urdf", str(BIPED_PATH))
    assert code == 2
    assert json.loads(err)["type"].endswith("/validation-error")
