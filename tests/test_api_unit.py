"""The HTTP layer in-process, with a fake planner on a thread pool (fast, deterministic).

These tests pin down the service's own behaviour - routing, error documents, CSV, batch
ordering, admission (503), time budgets (504), metrics, auth, OpenAPI - independently of the
real planner. tests/test_api_http.py runs the same service for real (uvicorn, process pool,
real planner).
"""

from __future__ import annotations

import asyncio
import io
import json
import math
import time
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from concurrent.futures import Executor, ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import orjson
import pytest
from PIL import Image

with warnings.catch_warnings():
    # Starlette nudges towards httpx2 at import; httpx is what this project uses.
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

import planner.api
from app.main import create_app
from app.openapi import batch_examples, dumps_openapi, plan_examples
from app.render import CSV_COLUMNS
from app.settings import Settings, defaults
from planner.answer.schemas import PlanRequest
from planner.errors import infeasible

ROOT = Path(__file__).resolve().parents[1]
PAPER = {"obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0}}
TALL = {"obstacle": {"height": 0.6, "width": 0.3, "distance": 1.0}}
PROBLEM = "application/problem+json"


# A fake planner --------------------------------------------------------------------------
class _Result:
    def __init__(self, doc: dict[str, Any]) -> None:
        self._doc = doc

    def document(self) -> dict[str, Any]:
        return self._doc


def _xz(n: int, k: float) -> dict[str, np.ndarray]:
    return {"x": np.linspace(0.0, k, n), "z": np.full(n, 0.1 * k)}


def fake_document(req: PlanRequest, n: int = 7) -> dict[str, Any]:
    t = np.arange(n) * req.sample_time
    leg = {
        "knee": _xz(n, 1.0),
        "ankle": _xz(n, 2.0),
        "foot_pitch": np.zeros(n),
        "support": np.array([True] * (n - 2) + [False] * 2),
    }
    joints = {
        f"{s}_{j}": np.full(n, 0.5) for s in ("left", "right") for j in ("hip", "knee", "ankle")
    }
    rates = {f"{s}_{j}": np.zeros(n) for s in ("left", "right") for j in ("hip", "knee", "ankle")}
    h = req.obstacle.height
    if math.isclose(h, 0.123):  # the fake's way to produce a broken (non-finite) result
        joints["left_knee"][3] = np.nan
    return {
        "feasible": True,
        "robot": {"name": "hrp2"},
        "request": req.model_dump(mode="json"),
        "step_over": {
            "first_leg": req.first_leg,
            "step_length": 0.5,
            "hip_height": 0.6,
            "rear_ankle_x": 0.7,
            "front_ankle_x": 1.2,
        },
        "footholds": [
            {"foot": "right", "x": 0.2, "lift_off": 0.9, "touch_down": 1.7, "kind": "approach"}
        ],
        "trajectory": {
            "t": t,
            "zmp_ref": t * 0.1,
            "zmp_first_loop": t * 0.1,
            "zmp": t * 0.1,
            "cog": _xz(n, 0.5),
            "hip": _xz(n, 0.6),
            "trunk_pitch": np.zeros(n),
            "left": leg,
            "right": leg,
            "joints": joints,
            "joint_velocities": rates,
            "joint_accelerations": rates,
            "joint_torques": rates,
        },
        "diagnostics": {
            "min_clearance": 0.03,
            "min_zmp_margin": 0.02,
            "max_zmp_error_first_loop": 0.05,
            "max_zmp_error": 0.004,
            "min_knee_angle": 0.3,
            "hip_height_raised": False,
            "adapter_corrections": 0,
            "timings_ms": {"preview": time.perf_counter() % 1.0, "total": 1.0},
        },
        "refinement": {"status": "solved" if req.refine.enabled else "not_requested"},
    }


def fake_plan(request: Any, second_stage_budget_s: float | None = None) -> _Result:
    req = planner.api.parse_request(request)
    if req.obstacle.height > 0.5:
        raise infeasible("the obstacle is taller than the fake allows", height=req.obstacle.height)
    if math.isclose(req.obstacle.height, 0.321):
        raise RuntimeError("a planner bug")
    return _Result(fake_document(req))


def fake_feasibility(request: Any, second_stage_budget_s: float | None = None) -> _Result:
    req = planner.api.parse_request(request)
    if req.obstacle.height > 0.5:
        return _Result({"feasible": False, "reason": "too tall for the fake"})
    return _Result(
        {
            "feasible": True,
            "reason": None,
            "step_length": 0.5,
            "hip_height": 0.6,
            "rear_ankle_x": 0.7,
            "front_ankle_x": 1.2,
        }
    )


def threads(workers: int, initializer: Any, initargs: tuple[Any, ...]) -> Executor:
    return ThreadPoolExecutor(workers, initializer=initializer, initargs=initargs)


@pytest.fixture(autouse=True)
def _fake_planner(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(planner.api, "plan", fake_plan)
    monkeypatch.setattr(planner.api, "feasibility", fake_feasibility)
    monkeypatch.setattr(planner.api, "warmup", lambda: None, raising=False)


def make_app(**overrides: Any) -> Any:
    return create_app(defaults(**overrides), executor_factory=threads)


@contextmanager
def running(app: Any) -> Iterator[TestClient]:
    """A client of ``app`` with its lifespan run and its (thread) pool warm."""
    with TestClient(app) as c:
        for _ in range(200):
            if c.get("/readyz").status_code == 200:
                break
            time.sleep(0.01)
        yield c


@pytest.fixture
def client() -> Iterator[TestClient]:
    with running(make_app(workers=2)) as c:
        yield c


def assert_problem(r: httpx.Response, status: int, slug: str | None = None) -> dict[str, Any]:
    assert r.status_code == status, r.text
    assert r.headers["content-type"] == PROBLEM
    doc = r.json()
    assert {"type", "title", "status", "detail"} <= doc.keys()
    assert doc["status"] == status
    if slug is not None:
        assert doc["type"] == f"https://stepover.dev/problems/{slug}"
    return doc


# Plans, CSV, determinism -------------------------------------------------------------------
def test_plan_returns_the_planners_document(client: TestClient) -> None:
    r = client.post("/v1/plan", json=PAPER)
    assert r.status_code == 200
    assert r.headers["content-type"] == "application/json"
    doc = r.json()
    assert doc["feasible"] is True
    assert doc["request"]["safety_margin"] == {"horizontal": 0.03, "vertical": 0.03}
    assert len(doc["trajectory"]["joints"]["left_knee"]) == 7
    assert "total;dur=" in r.headers["server-timing"]


def test_csv_has_a_unit_header_and_one_row_per_sample(client: TestClient) -> None:
    r = client.post("/v1/plan", params={"format": "csv"}, json=PAPER)
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/csv")
    lines = r.text.splitlines()
    header = lines[0].split(",")
    assert header == [name for name, _ in CSV_COLUMNS]
    assert header[:2] == ["t_s", "zmp_ref_m"]
    assert {"left_knee_x_m", "left_support", "joints_left_hip_rad", "right_foot_pitch_rad"} <= set(
        header
    )
    rows = [[float(v) for v in line.split(",")] for line in lines[1:]]
    assert len(rows) == 7
    assert all(len(row) == len(header) for row in rows)
    col = dict(zip(header, zip(*rows, strict=True), strict=True))
    assert col["t_s"] == pytest.approx([i * 0.005 for i in range(7)])
    assert col["left_support"] == (1, 1, 1, 1, 1, 0, 0)
    json_doc = client.post("/v1/plan", json=PAPER).json()
    assert list(col["left_knee_x_m"]) == json_doc["trajectory"]["left"]["knee"]["x"]


def test_pictures_of_a_plan(
    client: TestClient, monkeypatch: pytest.MonkeyPatch, paper_document: dict[str, Any]
) -> None:
    """?format=png|svg: the `stepover plot` figure; ?format=gif: the animated crossing. The
    real paper plan stands in for the fake one here: the pictures need a whole document."""
    monkeypatch.setattr(planner.api, "plan", lambda request, **_: _Result(paper_document))
    png = client.post("/v1/plan", params={"format": "png"}, json=PAPER)
    assert png.status_code == 200
    assert png.headers["content-type"] == "image/png"
    assert png.content[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = (int.from_bytes(png.content[i : i + 4], "big") for i in (16, 20))
    assert (width, height) == (900, 720)
    assert 20_000 < len(png.content) < 2_000_000
    svg = client.post("/v1/plan", params={"format": "svg"}, json=PAPER)
    assert svg.headers["content-type"] == "image/svg+xml"
    assert ET.fromstring(svg.content).tag == "{http://www.w3.org/2000/svg}svg"
    gif = client.post("/v1/plan", params={"format": "gif"}, json=PAPER)
    assert gif.headers["content-type"] == "image/gif"
    with Image.open(io.BytesIO(gif.content)) as im:
        assert im.format == "GIF" and im.n_frames > 20
    for fmt in ("bmp", "PNG", ""):
        doc = assert_problem(client.post("/v1/plan", params={"format": fmt}, json=PAPER), 422)
        assert doc["errors"][0]["loc"][-1] == "format"


def test_a_refused_plan_has_no_picture(client: TestClient) -> None:
    doc = assert_problem(
        client.post("/v1/plan", params={"format": "png"}, json=TALL), 422, "obstacle-infeasible"
    )
    assert doc["detail"]


def test_same_request_same_bytes_except_timings(client: TestClient) -> None:
    a = client.post("/v1/plan", json=PAPER, params={"timings": "false"})
    b = client.post("/v1/plan", json=PAPER, params={"timings": "false"})
    assert a.content == b.content
    assert a.json()["diagnostics"]["timings_ms"] == {}
    assert "server-timing" in a.headers  # the timings are still available
    c = client.post("/v1/plan", json=PAPER).json()
    assert c["diagnostics"].pop("timings_ms")
    assert orjson.dumps(c) == orjson.dumps(a.json() | {"diagnostics": c["diagnostics"]})


# Errors --------------------------------------------------------------------------------------
def test_infeasible_obstacle_is_422_with_reason(client: TestClient) -> None:
    r = client.post("/v1/plan", json=TALL)
    doc = assert_problem(r, 422, "obstacle-infeasible")
    assert doc["reason"]
    r = client.post(
        "/v1/feasibility", json={"obstacle": {"height": 0.6, "width": 0.3, "distance": 1}}
    )
    assert r.status_code == 200
    assert r.json() == {"feasible": False, "reason": "too tall for the fake"}


def test_non_finite_result_is_a_logged_500(client: TestClient, caplog: Any) -> None:
    r = client.post("/v1/plan", json={"obstacle": {"height": 0.123, "width": 0.05, "distance": 1}})
    assert_problem(r, 500, "internal-error")
    assert "nan" not in r.text.lower()
    assert any("non-finite" in rec.getMessage() for rec in caplog.records)


def test_planner_exception_is_a_500_problem(client: TestClient) -> None:
    r = client.post("/v1/plan", json={"obstacle": {"height": 0.321, "width": 0.05, "distance": 1}})
    assert_problem(r, 500, "internal-error")
    assert "planner bug" not in r.text  # internals stay in the log


@pytest.mark.parametrize(
    "body",
    [
        b"",
        b"not json",
        b"[1, 2]",
        b"null",
        b'{"obstacle": {"height": NaN, "width": 0.05, "distance": 1}}',
        b'{"obstacle": {"height": 1e999, "width": 0.05, "distance": 1}}',
        b'{"obstacle": {"height": 0.2, "width": 0.05, "distance": 1}, "extra": 1}',
        b'{"obstacle": {"height": true, "width": 0.05, "distance": 1}}',
        b'{"obstacle": {"height": 0.2, "width": 0.05, "distance": 1}, "robot": "asimo"}',
        b"\xff\xfe",
    ],
)
def test_invalid_bodies_are_422_problems(client: TestClient, body: bytes) -> None:
    for path in ("/v1/plan", "/v1/feasibility"):
        doc = assert_problem(client.post(path, content=body), 422, "validation-error")
        assert doc["errors"] and all({"loc", "msg"} <= e.keys() for e in doc["errors"])


def test_invalid_query_parameter_is_422_problem(client: TestClient) -> None:
    assert_problem(client.post("/v1/plan", params={"format": "xml"}, json=PAPER), 422)


def test_404_and_405_are_problems(client: TestClient) -> None:
    assert_problem(client.get("/nowhere"), 404, "not-found")
    assert_problem(client.get("/v1/robots/asimo"), 404, "robot-not-found")
    r = client.get("/v1/plan")
    assert_problem(r, 405, "method-not-allowed")
    assert r.headers["allow"] == "POST"


def test_body_limit_is_a_413_problem() -> None:
    with running(make_app(max_body_bytes=1024)) as c:
        big = b'{"obstacle": {"height": 0.2, "width": 0.05, "distance": 1}, "x": "' + b"a" * 2000
        assert_problem(c.post("/v1/plan", content=big + b'"}'), 413, "body-too-large")

        def chunks() -> Any:  # no Content-Length: the limit must hold while reading
            yield big
            yield b'"}'

        assert_problem(c.post("/v1/plan", content=chunks()), 413, "body-too-large")
        assert c.post("/v1/plan", json=PAPER).status_code == 200


# Batch -----------------------------------------------------------------------------------------
def test_batch_keeps_order_and_isolates_bad_items(client: TestClient) -> None:
    items = [
        PAPER,
        {"obstacle": {"height": "tall", "width": 0.05, "distance": 1}},
        {"obstacle": {"height": 0.6, "width": 0.3, "distance": 1}},
        {**PAPER, "first_leg": "left"},
        42,
    ]
    r = client.post("/v1/plans", json=items)
    assert r.status_code == 200
    out = r.json()
    assert len(out) == 5
    assert out[0]["feasible"] and out[0]["step_over"]["first_leg"] == "right"
    assert out[1]["type"].endswith("/validation-error")
    assert out[2]["type"].endswith("/obstacle-infeasible")
    assert out[3]["step_over"]["first_leg"] == "left"
    assert out[4]["status"] == 422


def test_batch_shape_errors(client: TestClient) -> None:
    assert_problem(client.post("/v1/plans", json=PAPER), 422, "validation-error")
    assert_problem(client.post("/v1/plans", json=[]), 422, "validation-error")
    assert_problem(client.post("/v1/plans", json=[PAPER] * 17), 422, "validation-error")
    assert client.post("/v1/plans", json=[PAPER] * 16).status_code == 200


def test_batch_runs_on_a_single_worker_without_queue() -> None:
    # With capacity 1 the batch gets one slot and runs its items one after the other.
    with running(make_app(workers=1, queue_depth=0)) as c:
        out = c.post("/v1/plans", json=[PAPER] * 3).json()
        assert [d["feasible"] for d in out] == [True, True, True]


# Admission and time budget ---------------------------------------------------------------------
def _run(coro: Any) -> Any:
    return asyncio.run(coro)


async def _warm(app: Any) -> None:
    """Start the app's pool and wait for it (plain ASGI calls run no lifespan)."""
    pool = app.state.service.pool
    pool.start()
    for _ in range(200):
        if pool.ready:
            return
        await asyncio.sleep(0.01)
    raise AssertionError("pool not ready")


def test_saturation_answers_503_at_once_with_retry_after() -> None:
    # "At once": the 503 is answered before either admitted request, each of which holds
    # the one worker for 1 s (an order of answers, not a clock: a test that wanted the 503
    # within 0.1 s would fail on a busy machine).
    app = make_app(workers=1, queue_depth=1, test_delay_s=1.0)
    done: list[int] = []

    async def scenario() -> list[tuple[int, httpx.Response]]:
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://t") as c:
            await _warm(app)

            async def one(delay: float) -> tuple[int, httpx.Response]:
                await asyncio.sleep(delay)
                r = await c.post("/v1/feasibility", json=PAPER)
                done.append(r.status_code)
                return r.status_code, r

            return await asyncio.gather(one(0), one(0.05), one(0.1))

    results = _run(scenario())
    statuses = sorted(s for s, _ in results)
    assert statuses == [200, 200, 503]
    assert done == [503, 200, 200]
    r = next(r for s, r in results if s == 503)
    assert r.headers["retry-after"] == "1"
    assert_problem(r, 503, "overloaded")
    app.state.service.pool.shutdown()


def test_time_budget_gives_504_and_keeps_the_slot_until_the_worker_is_done() -> None:
    # The worker sleeps 2 s, the budget is 0.2 s: the 504 comes while the worker still
    # sleeps (its slot still taken), which says it came at the budget, not after the work,
    # with no clock in the test (one that wanted the answer within 0.5 s failed at 0.52 s
    # on a busy machine).
    app = make_app(workers=1, queue_depth=0, test_delay_s=2.0, time_budget_s=0.2)
    pool = app.state.service.pool

    async def scenario() -> None:
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://t") as c:
            await _warm(app)
            r = await c.post("/v1/plan", json=PAPER)
            assert_problem(r, 504, "time-budget-exceeded")
            assert pool.in_flight == 1  # the worker is still sleeping: the slot stays taken
            assert (await c.post("/v1/plan", json=PAPER)).status_code == 503
            for _ in range(500):
                if pool.in_flight == 0:
                    break
                await asyncio.sleep(0.02)
            assert pool.in_flight == 0

    _run(scenario())
    pool.shutdown()


def test_batch_items_past_the_budget_become_504_items() -> None:
    # The first item has 0.8 s of margin for its answer (a first rendering may import
    # what it needs; 0.15 s of margin was missed when run beside other test files); the
    # second cannot start before 1.0 s nor end before 2.0 s, past the budget.
    app = make_app(workers=1, queue_depth=0, test_delay_s=1.0, time_budget_s=1.8)
    with running(app) as c:
        out = c.post("/v1/plans", json=[PAPER, PAPER, PAPER]).json()
        assert out[0]["feasible"] is True
        assert [d.get("status") for d in out[1:]] == [504, 504]


def test_the_planner_gets_what_the_time_budget_leaves(monkeypatch: pytest.MonkeyPatch) -> None:
    # The second stage may take the request's time left less the rendering reserve; the
    # library's own default applies without a deadline.
    import time

    from app import worker

    opts = worker.Options(deadline=time.monotonic() + 20.0)
    assert 20.0 - worker.RENDER_RESERVE_S - 1.0 < worker.second_stage_budget(opts) <= 17.0
    assert worker.second_stage_budget(worker.Options()) is None
    assert worker.second_stage_budget(worker.Options(deadline=time.monotonic() - 1)) == 0.0
    seen: list[float | None] = []

    def spy(request: Any, second_stage_budget_s: float | None = None) -> _Result:
        seen.append(second_stage_budget_s)
        return fake_plan(request)

    monkeypatch.setattr(planner.api, "plan", spy)
    with running(make_app(workers=1, time_budget_s=12.0)) as c:
        assert c.post("/v1/plan", json=PAPER).status_code == 200
    assert len(seen) == 1 and seen[0] is not None
    assert 12.0 - worker.RENDER_RESERVE_S - 2.0 < seen[0] <= 12.0 - worker.RENDER_RESERVE_S


def test_the_library_default_budget_is_the_services() -> None:
    # A request gets the same second-stage time from the CLI or the library as from the
    # service with its default budget (the deadline-bound grid obstacles then agree).
    from app import worker
    from planner.pipeline.run import SECOND_STAGE_BUDGET_S

    default = Settings.model_fields["time_budget_s"].default
    assert default - worker.RENDER_RESERVE_S == SECOND_STAGE_BUDGET_S == 27.0


# Auth, CORS, health, metrics ---------------------------------------------------------------------
def test_api_key_guards_v1_only() -> None:
    with running(make_app(api_key="s3cret")) as c:
        r = c.post("/v1/plan", json=PAPER)
        assert_problem(r, 401, "unauthorized")
        assert r.headers["www-authenticate"].startswith("Bearer")
        assert_problem(c.get("/v1/robots", headers={"Authorization": "Bearer wrong"}), 401)
        assert_problem(c.get("/v1/robots", headers={"Authorization": "Basic s3cret"}), 401)
        ok = {"Authorization": "Bearer s3cret"}
        assert c.post("/v1/plan", json=PAPER, headers=ok).status_code == 200
        for path in ("/healthz", "/readyz", "/metrics", "/docs", "/redoc", "/openapi.json"):
            assert c.get(path).status_code == 200, path
        spec = c.get("/openapi.json").json()
        assert spec["paths"]["/v1/plan"]["post"]["security"] == [{"bearerAuth": []}]


def test_no_api_key_means_open(client: TestClient) -> None:
    assert client.get("/v1/robots").status_code == 200


def test_cors_only_when_configured(client: TestClient) -> None:
    pre = {"Origin": "https://ui.example", "Access-Control-Request-Method": "POST"}
    assert "access-control-allow-origin" not in client.options("/v1/plan", headers=pre).headers
    with running(make_app(cors_origins=["https://ui.example"])) as c:
        r = c.options("/v1/plan", headers=pre)
        assert r.headers["access-control-allow-origin"] == "https://ui.example"


def test_health_ready_and_robots(client: TestClient) -> None:
    assert client.get("/healthz").json() == {"status": "ok"}
    for _ in range(100):
        r = client.get("/readyz")
        if r.status_code == 200:
            break
        time.sleep(0.02)
    assert r.json()["ready"] is True
    robots = client.get("/v1/robots").json()["robots"]
    assert [m["name"] for m in robots] == ["hrp2", "talos"]  # the test extra has talos
    assert client.get("/v1/robots/hrp2").json() == robots[0]
    assert client.get("/v1/robots/talos").json() == robots[1]


def test_readyz_is_503_until_workers_are_warm(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(planner.api, "warmup", lambda: time.sleep(0.5), raising=False)
    with TestClient(make_app(workers=1)) as c:  # not `running`: we want it cold
        r = c.get("/readyz")
        assert_problem(r, 503, "not-ready")
        assert r.headers["retry-after"]
        # Planning requests are turned away at once too, rather than queued behind warm-up.
        r = c.post("/v1/plan", json=PAPER)
        assert_problem(r, 503, "not-ready")
        assert r.headers["retry-after"] == "1"
        time.sleep(0.7)
        assert c.get("/readyz").status_code == 200
        assert c.post("/v1/plan", json=PAPER).status_code == 200


def test_metrics_count_routes_statuses_and_solver_outcomes(client: TestClient) -> None:
    client.post("/v1/plan", json=PAPER)
    client.post("/v1/plan", json={**PAPER, "refine": {"enabled": True}})
    client.post("/v1/plan", content=b"{")
    client.get("/v1/robots/nobody")
    text = client.get("/metrics").text
    assert 'stepover_http_requests_total{method="POST",route="/v1/plan",status="200"} 2.0' in text
    assert 'stepover_http_requests_total{method="POST",route="/v1/plan",status="422"} 1.0' in text
    assert 'route="/v1/robots/{name}",status="404"' in text
    assert 'stepover_refinement_outcomes_total{status="not_requested"} 1.0' in text
    assert 'stepover_refinement_outcomes_total{status="solved"} 1.0' in text
    assert "stepover_http_request_duration_seconds_bucket" in text


# Settings ----------------------------------------------------------------------------------------
def test_settings_from_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("STEPOVER_WORKERS", "3")
    monkeypatch.setenv("STEPOVER_QUEUE_DEPTH", "0")
    monkeypatch.setenv("STEPOVER_CORS_ORIGINS", "https://a.example, https://b.example")
    monkeypatch.setenv("STEPOVER_API_KEY", "")
    s = Settings()
    assert (s.workers, s.queue_depth, s.capacity) == (3, 0, 3)
    assert s.cors_origins == ["https://a.example", "https://b.example"]
    assert s.api_key is None
    assert defaults().workers >= 1 and defaults().queue_depth == 4  # env ignored
    monkeypatch.setenv("STEPOVER_WORKERS", "0")
    with pytest.raises(ValueError):
        Settings()


def test_warm_robots_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    # HRP-2's second-stage solvers by default; a comma-separated list of built-in names;
    # an unknown name fails at start-up, not in a worker's warm-up.
    assert defaults().warm_robots == ["hrp2"]
    monkeypatch.setenv("STEPOVER_WARM_ROBOTS", "hrp2, talos")
    assert Settings().warm_robots == ["hrp2", "talos"]
    monkeypatch.setenv("STEPOVER_WARM_ROBOTS", "")
    assert Settings().warm_robots == []
    monkeypatch.setenv("STEPOVER_WARM_ROBOTS", "hrp2,asimo")
    with pytest.raises(ValueError, match="unknown robot 'asimo'"):
        Settings()


def test_a_worker_warms_the_robots_it_is_given(monkeypatch: pytest.MonkeyPatch) -> None:
    import multiprocessing

    from app.worker import init_worker

    seen: list = []
    monkeypatch.setattr(planner.api, "warmup", lambda refine, robots: seen.append((refine, robots)))
    ready = multiprocessing.get_context("spawn").Value("i", 0)
    init_worker(ready, True, ("talos",))
    assert seen == [(True, ("talos",))] and ready.value == 1


# OpenAPI ------------------------------------------------------------------------------------------
def test_committed_openapi_matches_the_app() -> None:
    generated = dumps_openapi(create_app(defaults()).openapi())
    committed = (ROOT / "openapi" / "openapi.json").read_text()
    assert generated == committed, "run: python scripts/export_openapi.py"


def test_every_schema_property_is_described() -> None:
    spec = create_app(defaults()).openapi()
    missing = [
        f"{name}.{prop}"
        for name, schema in spec["components"]["schemas"].items()
        for prop, sub in schema.get("properties", {}).items()
        if not sub.get("description")
    ]
    assert missing == []


def test_openapi_examples_are_valid_requests(client: TestClient) -> None:
    for name, ex in plan_examples().items():
        PlanRequest.model_validate(ex["value"])  # the docs' "Try it out" sends these
        r = client.post("/v1/feasibility", json=ex["value"])
        assert r.status_code == 200, name
        if name == "within_joint_limits":  # what its summary promises
            assert r.json()["feasible"] is True
    assert plan_examples()["paper"]["value"] == PAPER
    batch = batch_examples()["two"]["value"]
    assert client.post("/v1/plans", json=batch).status_code == 200


def test_docs_pages_are_served(client: TestClient) -> None:
    import re

    for path in ("/docs", "/redoc"):
        r = client.get(path)
        assert r.status_code == 200 and "text/html" in r.headers["content-type"]
        assert "default-src 'self'" in r.headers["content-security-policy"]
        # Every script, style and icon from the service itself (tests/test_docs_browser.py
        # checks what a real browser loads).
        refs = re.findall(r"""(?:src|href)=["']([^"']+)["']""", r.text)
        refs += re.findall(r"""url: ?["']([^"']+)["']""", r.text)
        assert refs and all(u.startswith("/") for u in refs), refs
        for u in refs:
            assert client.get(u).status_code == 200, u
    spec = client.get("/openapi.json").json()
    body = spec["paths"]["/v1/plan"]["post"]["requestBody"]["content"]["application/json"]
    assert body["examples"]["paper"]["value"] == PAPER
    assert json.dumps(spec)  # plain JSON


def test_error_texts_are_capped(client: TestClient) -> None:
    # The planner's message quotes an unknown robot name; a long one must not bloat the reply.
    r = client.post("/v1/plan", json={**PAPER, "robot": "z" * 60_000})
    doc = assert_problem(r, 422, "validation-error")
    assert len(r.content) < 2_000
    assert doc["errors"][0]["msg"].endswith("…")


# A worker that dies (issue 11) ---------------------------------------------------------------
@pytest.mark.parametrize("wait", [False, True])
def test_a_stopped_process_pool_ends_its_workers(wait: bool) -> None:
    """The production executor's shutdown ends its workers even while they warm up, and
    without waiting returns at once (pebble's stop() alone left them running)."""
    import os

    from app.localserver import spawned_workers, workers_left
    from app.pool import ReplacingProcessPool

    me = os.getpid()
    assert spawned_workers(me) == []
    pool = ReplacingProcessPool(2, time.sleep, (60.0,))  # a 60 s "warm-up"
    pool.start()
    for _ in range(200):
        if len(spawned_workers(me)) == 2:
            break
        time.sleep(0.05)
    assert len(spawned_workers(me)) == 2
    t0 = time.perf_counter()
    pool.shutdown(wait=wait)
    returned_s = time.perf_counter() - t0
    assert workers_left(me, 5.0) == []
    # Not after the workers' 60 s "warm-up": they were ended, not waited for.
    assert returned_s < 30.0, returned_s


class _Dying(ThreadPoolExecutor):
    """Threads whose first ``deaths`` planning tasks are lost as with a killed worker (which
    pebble replaces, running the initializer again)."""

    def __init__(self, deaths: int, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.init = (kwargs["initializer"], kwargs["initargs"])
        self.deaths = deaths
        self.tasks = 0

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> Any:
        from pebble import ProcessExpired

        if fn.__name__ != "compute":
            return super().submit(fn, *args, **kwargs)
        self.tasks += 1
        if self.tasks > self.deaths:
            return super().submit(fn, *args, **kwargs)

        def died() -> None:
            time.sleep(0.05)
            self.init[0](*self.init[1])  # the replacement warms up
            raise ProcessExpired("Abnormal termination", code=-9, pid=12345)

        return super().submit(died)


def dying_app(deaths: int) -> tuple[Any, list[_Dying]]:
    made: list[_Dying] = []

    def factory(workers: int, initializer: Any, initargs: tuple[Any, ...]) -> Executor:
        made.append(_Dying(deaths, workers, initializer=initializer, initargs=initargs))
        return made[-1]

    return create_app(defaults(workers=2), executor_factory=factory), made


def test_a_task_lost_with_its_worker_is_retried_once() -> None:
    app, made = dying_app(deaths=1)
    with running(app) as c:
        r = c.post("/v1/plan", json=PAPER)
        assert r.status_code == 200, r.text
        assert r.json()["step_over"]["step_length"] == 0.5
        state = c.get("/readyz").json()
        assert state["lost_tasks"] == 1 and state["retried"] == 1 and state["restarts"] == 0
        assert made[0].tasks == 2  # the same executor: nothing restarted
        assert "stepover_pool_lost_tasks 1.0" in c.get("/metrics").text


def test_a_task_lost_twice_is_a_503_with_retry_after_never_500() -> None:
    app, _ = dying_app(deaths=2)
    with running(app) as c:
        r = c.post("/v1/feasibility", json=PAPER)
        assert_problem(r, 503, "worker-lost")
        assert r.headers["retry-after"] == "1"
        assert c.post("/v1/feasibility", json=PAPER).status_code == 200  # the next is served


def test_batch_items_lost_with_a_worker_are_retried() -> None:
    app, _ = dying_app(deaths=2)
    with running(app) as c:
        r = c.post("/v1/plans", json=[PAPER, PAPER, PAPER])
        assert r.status_code == 200
        assert ["feasible" in x for x in r.json()] == [True, True, True]


def test_render_names_the_planners_wall_clock_fields() -> None:
    # app.render keeps its own copy (the event loop's process does not import the
    # optimisation's modules); the two must not drift apart.
    from app import render
    from planner.optimisation.second_stage import WALL_CLOCK

    assert render.WALL_CLOCK == WALL_CLOCK
    doc = {
        "diagnostics": {"timings_ms": {"total": 1.0}},
        "second_stage": {"status": "solved", "solve_time": 0.5, "build_time": 0.0},
        "refinement": {"status": "solved", "solve_time": 0.7, "build_time": 0.0, "rounds": 1},
    }
    out = render.without_timings(doc)
    assert out["diagnostics"]["timings_ms"] == {}
    assert out["second_stage"] == {"status": "solved"}
    assert out["refinement"] == {"status": "solved", "rounds": 1}
    assert doc["refinement"]["solve_time"] == 0.7  # the input is left as it was
