"""The envelope routes over HTTP (app.envelopes): a built-in robot's from its atlas, any
robot's from a sweep job (issue 28)."""

from __future__ import annotations

import shutil
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from app.localserver import LocalServer
from planner.cache import cache_dir
from planner.robot.builtin import builtin_robots
from planner.robot.model import robot_to_dict

PROBLEM = "application/problem+json"


@pytest.fixture(scope="module")
def server(tmp_path_factory) -> Iterator[LocalServer]:
    # a cache of its own (the sweep's node files and atlas go there), with the compiled
    # kernels of this one
    cache = tmp_path_factory.mktemp("cache") / "stepover"
    if cache_dir().is_dir():
        shutil.copytree(cache_dir(), cache, ignore=shutil.ignore_patterns("atlas"))
    env = {
        "STEPOVER_WORKERS": "1",
        "STEPOVER_WARM_REFINE": "false",
        "STEPOVER_CACHE_DIR": str(cache),
    }
    with LocalServer(env) as s:
        s.cache = cache  # type: ignore[attr-defined]
        yield s


@pytest.fixture(scope="module")
def http(server: LocalServer) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=server.url, timeout=60.0) as c:
        yield c


def test_a_builtin_robots_envelope_is_answered_from_its_atlas(http) -> None:
    t0 = time.perf_counter()
    r = http.get("/v1/robots/hrp2/envelope")
    assert r.status_code == 200, r.text
    assert time.perf_counter() - t0 < 1.0
    doc = r.json()
    assert doc["robot"] == "hrp2" and doc["safety_margin"] == {"horizontal": 0.03, "vertical": 0.03}
    widths = {round(c["width"], 6): c for c in doc["widths"]}
    # the paper's obstacle (0.20 x 0.05 m) is inside HRP-2's envelope
    assert widths[0.06]["max_height"] >= 0.20
    assert all(c["limit"] for c in doc["cells"] if c["status"] == "refused")


def test_the_margins_move_the_envelope(http) -> None:
    a = http.get("/v1/robots/hrp2/envelope", params={"horizontal": 0.03, "vertical": 0.03}).json()
    b = http.get("/v1/robots/hrp2/envelope", params={"horizontal": 0.02, "vertical": 0.05}).json()
    wa = [round(c["width"], 6) for c in a["widths"]]
    wb = [round(c["width"], 6) for c in b["widths"]]
    assert [round(w + 0.02, 6) for w in wa] == wb[: len(wa)]
    ha = {round(c["width"], 6): c["max_height"] for c in a["widths"]}
    hb = {round(c["width"] - 0.02, 6): c["max_height"] for c in b["widths"]}
    for w, h in ha.items():
        if h is not None:
            assert hb[w] == pytest.approx(h - 0.02)


@pytest.mark.parametrize(
    ("fmt", "media", "magic"),
    [("png", "image/png", b"\x89PNG"), ("svg", "image/svg+xml", b"<?xml")],
)
def test_the_envelope_is_a_picture_too(http, fmt, media, magic) -> None:
    r = http.get("/v1/robots/hrp2/envelope", params={"format": fmt})
    assert r.status_code == 200 and r.headers["content-type"].startswith(media)
    assert r.content.startswith(magic)


def test_bad_envelope_requests(http) -> None:
    r = http.get("/v1/robots/nobody/envelope")
    assert r.status_code == 404 and r.headers["content-type"] == PROBLEM
    assert "nobody" in r.json()["detail"]
    assert http.get("/v1/robots/hrp2/envelope", params={"horizontal": -1}).status_code == 422
    assert http.get("/v1/robots/hrp2/envelope", params={"format": "gif"}).status_code == 422
    assert http.get("/v1/envelope/jobs/none").status_code == 404
    for body in (
        b"{",
        b'{"robot": {"name": "x"}}',
        b'{"robot": "hrp2", "heights": {"first": 0.1, "last": 0.9, "step": 0.006}}',
        b'{"robot": "hrp2", "extra": 1}',
    ):
        r = http.post("/v1/envelope", content=body, headers={"content-type": "application/json"})
        assert r.status_code == 422, (body, r.text)
        assert r.headers["content-type"] == PROBLEM


def test_a_posted_robots_envelope_comes_from_a_sweep_job(http, server) -> None:
    robot = robot_to_dict(builtin_robots()["hrp2"])
    robot["name"] = "hrp2-heavier"
    robot["links"]["trunk"]["mass"] += 1.0
    body = {
        "robot": robot,
        "heights": {"first": 0.23, "last": 0.73, "step": 0.5},
        "widths": {"first": 0.11, "last": 0.11, "step": 0.04},
    }
    r = http.post("/v1/envelope", json=body)
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["total"] == 2 and job["status"] in ("queued", "running")
    assert r.headers["location"] == job["href"]
    again = http.post("/v1/envelope", json=body).json()
    assert again["id"] == job["id"]  # the same robot and grid: the same job
    t0 = time.monotonic()
    while job["status"] in ("queued", "running") and time.monotonic() - t0 < 180:
        time.sleep(1.0)
        job = http.get(job["href"]).json()
        assert 0 <= job["done"] <= job["total"]
    assert job["status"] == "done", job
    env = job["envelope"]
    assert env["robot"] == "hrp2-heavier"
    (col,) = env["widths"]
    assert col["width"] == pytest.approx(0.05) and col["max_height"] == pytest.approx(0.20)
    assert col["limit_above"] == "hip height"
    png = http.get(job["href"], params={"format": "png"})
    assert png.status_code == 200 and png.content.startswith(b"\x89PNG")
    files = list(Path(server.cache, "atlas").glob("atlas-hrp2-heavier-*.npz"))
    assert len(files) == 1
