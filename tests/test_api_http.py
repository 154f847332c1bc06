"""The real service over HTTP: uvicorn subprocesses on free 127.0.0.1 ports, process pool,
real planner.

Two servers per module: ``server`` with the default configuration (2 workers, no auth), and
``tight``, a deliberately small one (1 worker, no queue, an API key, and the test-only delay
STEPOVER_TEST_DELAY_S making every task slow) for saturation (503), time budget (504),
auth (401) and health-under-load checks.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Iterator
from importlib import resources
from typing import Any

import httpx
import orjson
import pytest
from plans import BIPED_LEGS

from app.localserver import LocalServer
from app.render import CSV_COLUMNS, LATERAL_CSV_COLUMNS
from planner.robot.builtin import builtin_robots
from planner.robot.model import robot_to_dict

PAPER = {"obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0}}
TALL = {"obstacle": {"height": 0.60, "width": 0.30, "distance": 1.0}}
PROBLEM = "application/problem+json"
KEY = "test-key-123"


# Nothing here asks for the refinement, so the workers skip building its solver (a minute).
COLD_REFINE = {"STEPOVER_WARM_REFINE": "false"}


@pytest.fixture(scope="module")
def server() -> Iterator[LocalServer]:
    with LocalServer({"STEPOVER_WORKERS": "2", **COLD_REFINE}) as s:
        yield s


@pytest.fixture(scope="module")
def http(server: LocalServer) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=server.url, timeout=60.0) as c:
        yield c


@pytest.fixture(scope="module")
def tight() -> Iterator[LocalServer]:
    env = {
        "STEPOVER_WORKERS": "1",
        "STEPOVER_QUEUE_DEPTH": "0",
        "STEPOVER_TEST_DELAY_S": "1.5",
        "STEPOVER_TIME_BUDGET_S": "1.0",
        "STEPOVER_API_KEY": KEY,
        **COLD_REFINE,
    }
    with LocalServer(env) as s:
        yield s


def assert_problem(r: httpx.Response, status: int, slug: str | None = None) -> dict[str, Any]:
    assert r.status_code == status, r.text[:500]
    assert r.headers["content-type"] == PROBLEM
    doc = r.json()
    assert {"type", "title", "status", "detail"} <= doc.keys()
    assert doc["status"] == status
    if slug is not None:
        assert doc["type"] == f"https://stepover.dev/problems/{slug}"
    return doc


def _all_numbers_finite(node: Any) -> bool:
    if isinstance(node, dict):
        return all(_all_numbers_finite(v) for v in node.values())
    if isinstance(node, list):
        return all(_all_numbers_finite(v) for v in node)
    if isinstance(node, float):
        return math.isfinite(node)
    return True


# The plan ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def paper_http(http: httpx.Client) -> httpx.Response:
    return http.post("/v1/plan", json=PAPER)


def test_paper_case_plan_follows_the_contract(paper_http: httpx.Response) -> None:
    r = paper_http
    assert r.status_code == 200, r.text[:1000]
    assert r.headers["content-type"] == "application/json"
    doc = r.json()
    assert doc["feasible"] is True
    assert doc["robot"]["name"] == "hrp2"
    assert doc["request"]["obstacle"] == PAPER["obstacle"]
    assert doc["request"]["first_leg"] == "right" and doc["request"]["sample_time"] == 0.005
    so = doc["step_over"]
    assert {"first_leg", "step_length", "hip_height", "rear_ankle_x", "front_ankle_x"} <= so.keys()
    assert so["rear_ankle_x"] < 1.0 and so["front_ankle_x"] > 1.05
    assert all(
        {"foot", "x", "lift_off", "touch_down", "kind"} <= f.keys() for f in doc["footholds"]
    )
    tr = doc["trajectory"]
    n = len(tr["t"])
    assert n > 100
    assert tr["t"][1] - tr["t"][0] == pytest.approx(0.005)
    series = [tr["zmp_ref"], tr["zmp_first_loop"], tr["zmp"], tr["trunk_pitch"]]
    series += [tr[k][a] for k in ("cog", "hip") for a in ("x", "z")]
    for side in ("left", "right"):
        leg = tr[side]
        series += [leg["knee"]["x"], leg["knee"]["z"], leg["ankle"]["x"], leg["ankle"]["z"]]
        series += [leg["foot_pitch"], leg["support"]]
    series += list(tr["joints"].values())
    assert doc["plane"] == "3d"  # the default: the six joints of each leg, y everywhere
    assert len(tr["joints"]) == 12
    series += [tr[k] for k in ("zmp_ref_y", "zmp_first_loop_y", "zmp_y")]
    series += [tr[k]["y"] for k in ("cog", "hip")]
    series += [tr[s][p]["y"] for s in ("left", "right") for p in ("knee", "ankle")]
    assert all(len(s) == n for s in series)
    assert all(isinstance(v, bool) for v in tr["left"]["support"])
    diag = doc["diagnostics"]
    for key in (
        "min_clearance",
        "min_zmp_margin",
        "max_zmp_error_first_loop",
        "max_zmp_error",
        "min_knee_angle",
        "hip_height_raised",
        "adapter_corrections",
        "timings_ms",
    ):
        assert key in diag
    assert diag["min_clearance"] > 0
    assert doc["refinement"]["status"] == "not_requested"
    assert _all_numbers_finite(doc)
    assert b"null" not in r.content.split(b'"trajectory"')[1]  # no numpy NaN written as null


def test_plan_is_gzipped_when_accepted(http: httpx.Client, paper_http: httpx.Response) -> None:
    # httpx asks for gzip and decodes it; the wire size is what was downloaded
    assert paper_http.headers["content-encoding"] == "gzip"
    assert "accept-encoding" in paper_http.headers["vary"].lower()
    wire, size = paper_http.num_bytes_downloaded, len(paper_http.content)
    # a third of the JSON; measured 364 kB for 1.10 MB, where the plan without velocities,
    # accelerations and 9-decimal positions was 636 kB uncompressed before gzip was offered
    # a 3-D plan (the default): 2.2 MB of JSON, 0.79 MB sent
    assert wire < 0.4 * size and wire < 900_000, (wire, size)
    plain = http.post("/v1/plan", json=PAPER, headers={"Accept-Encoding": "identity"})
    assert "content-encoding" not in plain.headers
    assert plain.num_bytes_downloaded == len(plain.content)
    assert abs(len(plain.content) - size) < 1000  # the timings differ (second stage too)
    a, b = orjson.loads(plain.content), paper_http.json()
    for doc in (a, b):  # wall-clock times: the plan's and the second stage's
        doc["diagnostics"].pop("timings_ms")
        doc["second_stage"].pop("solve_time", None)
        doc["second_stage"].pop("build_time", None)
    assert a == b


def test_plan_as_csv(http: httpx.Client, paper_http: httpx.Response) -> None:
    r = http.post("/v1/plan", params={"format": "csv", "timings": "false"}, json=PAPER)
    assert r.status_code == 200
    assert r.headers["content-type"] == "text/csv; charset=utf-8"
    lines = r.text.splitlines()
    # a 3-D plan (the default): the lateral columns after the sagittal ones
    names = [name for name, _ in CSV_COLUMNS + LATERAL_CSV_COLUMNS]
    assert lines[0] == ",".join(names)
    assert lines[0].startswith("t_s,zmp_ref_m,")
    assert "left_knee_x_m" in lines[0] and "joints_right_ankle_rad" in lines[0]
    assert "zmp_y_m" in lines[0] and "joints_left_hip_roll_rad" in lines[0]
    doc = paper_http.json()
    assert len(lines) - 1 == len(doc["trajectory"]["t"])
    first = [float(v) for v in lines[1].split(",")]
    assert first[0] == doc["trajectory"]["t"][0]
    assert first[1] == doc["trajectory"]["zmp_ref"][0]


def test_same_request_same_bytes(http: httpx.Client, paper_http: httpx.Response) -> None:
    a = http.post("/v1/plan", json=PAPER, params={"timings": "false"})
    b = http.post("/v1/plan", json=PAPER, params={"timings": "false"})
    assert a.status_code == 200 and a.content == b.content
    assert a.json()["diagnostics"]["timings_ms"] == {}
    # Without the flag only the timings differ.
    full = paper_http.json()
    assert full["diagnostics"]["timings_ms"]
    full["diagnostics"]["timings_ms"] = {}
    for k in ("solve_time", "build_time"):  # the second stage's wall-clock times
        full["second_stage"].pop(k, None)
    assert orjson.dumps(full) == a.content


def test_two_workers_answer_the_same_bytes(http: httpx.Client) -> None:
    # Issue 26: every wall-clock figure is among diagnostics.timings_ms (the second stage's
    # and the refinement's solve and build times too), so ?timings=false answers are a pure
    # function of the request. Sent at once to the two-worker pool, the two requests run on
    # two workers; with the refinement too.
    from concurrent.futures import ThreadPoolExecutor

    refined = {**PAPER, "refine": {"enabled": True, "max_wall_time": 10.0}}
    for req in (PAPER, refined):
        with ThreadPoolExecutor(2) as pool:
            a, b = pool.map(
                lambda _, r=req: http.post("/v1/plan", json=r, params={"timings": "false"}),
                range(2),
            )
        assert a.status_code == b.status_code == 200, a.text[:300]
        assert a.content == b.content
        doc = a.json()
        assert doc["diagnostics"]["timings_ms"] == {}
        for block in ("second_stage", "refinement"):
            assert not {"solve_time", "build_time"} & set(doc[block]), block
        assert "second_stage_solve" in a.headers["server-timing"]
        if req is refined:
            assert doc["refinement"]["status"] == "solved"
            assert "refine_solve" in a.headers["server-timing"]


def test_feasibility(http: httpx.Client) -> None:
    r = http.post("/v1/feasibility", json=PAPER)
    assert r.status_code == 200
    doc = r.json()
    assert doc["feasible"] is True and doc["reason"] is None
    assert {"step_length", "hip_height", "rear_ankle_x", "front_ankle_x"} <= doc.keys()
    r = http.post("/v1/feasibility", json=TALL)
    assert r.status_code == 200
    doc = r.json()
    assert doc["feasible"] is False and len(doc["reason"]) > 20


def test_refined_request_with_shorter_single_supports_is_answered(http: httpx.Client) -> None:
    # issue 11: HTTP 500 (IndexError in the first refinement's grid, an empty clearance
    # span, at 1.5 s). 1.2 s: the faster crossing, whose solvers a worker builds at warm-up
    # (the refinement runs the second stage's; another timing would build them here, 30 s).
    req = {
        "obstacle": {"height": 0.20, "width": 0.02, "distance": 1.0},
        "safety_margin": {"horizontal": 0.02, "vertical": 0.02},
        "refine": {"enabled": True},
        "gait": {"step_times": {"over_single": 1.2}},
        "limits": "report",  # the chain's plan refined (the second stage: test_executable)
    }
    r = http.post("/v1/feasibility", json=req)
    assert r.status_code == 200, r.text[:300]
    assert r.json()["feasible"] is True
    r = http.post("/v1/plan", json=req)
    assert r.status_code == 200, r.text[:300]
    doc = r.json()
    assert doc["request"]["gait"]["step_times"]["over_single"] == 1.2
    assert doc["refinement"]["status"] in {"solved", "max_time", "infeasible", "failed"}


def test_infeasible_plan_is_422_with_reason(http: httpx.Client) -> None:
    doc = assert_problem(http.post("/v1/plan", json=TALL), 422, "obstacle-infeasible")
    assert doc["reason"]


def test_batch(http: httpx.Client, paper_http: httpx.Response) -> None:
    # two plans in one worker, within the budget: the paper's chain alone, as the paper
    # plans it (in 3-D its knees enter the boundary: the default's second stage is needed)
    chain = {**PAPER, "limits": "report", "plane": "sagittal"}
    items = [chain, {"obstacle": {"height": -1, "width": 0.05, "distance": 1}}, TALL, chain]
    r = http.post("/v1/plans", json=items, params={"timings": "false"})
    assert r.status_code == 200
    out = r.json()
    assert len(out) == 4
    assert out[0].get("feasible") is True, out[0]
    assert out[3] == out[0]
    assert out[1]["status"] == 422 and out[1]["type"].endswith("/validation-error")
    assert out[2]["status"] == 422 and out[2]["type"].endswith("/obstacle-infeasible")
    assert out[0]["trajectory"]["t"] == paper_http.json()["trajectory"]["t"]


def test_robots(http: httpx.Client) -> None:
    doc = http.get("/v1/robots").json()
    robots = doc["robots"]
    # the test extra installs the robots extra: Talos is served, nothing is unavailable
    assert [r["name"] for r in robots] == ["hrp2", "talos"]
    assert robots[0] == robot_to_dict(builtin_robots()["hrp2"])
    assert robots[1] == robot_to_dict(builtin_robots()["talos"])
    assert doc["unavailable"] == {}
    assert http.get("/v1/robots/hrp2").json() == robots[0]
    assert http.get("/v1/robots/talos").json() == robots[1]
    assert_problem(http.get("/v1/robots/asimo"), 404, "robot-not-found")


BIPED = resources.files("planner").joinpath("data/biped.urdf").read_text()


def test_a_urdf_in_the_request_is_planned_for(http: httpx.Client) -> None:
    body = {
        "obstacle": {"height": 0.10, "width": 0.05, "distance": 1.0},
        "robot": {"urdf": BIPED, "legs": BIPED_LEGS, "name": "my-biped"},
    }
    r = http.post("/v1/plan", json=body)
    assert r.status_code == 200, r.text[:500]
    doc = r.json()
    assert doc["robot"]["name"] == "my-biped"
    assert (doc["robot"]["thigh_length"], doc["robot"]["shank_length"]) == pytest.approx(
        (0.30, 0.28)
    )
    assert doc["diagnostics"]["min_clearance"] >= 0.03 - 1e-6
    assert doc["request"]["robot"]["urdf"] == BIPED  # the request echoed with its defaults


@pytest.mark.parametrize(
    ("robot", "loc", "words"),
    [
        ({"urdf": "<robot name='x'>", "legs": BIPED_LEGS}, ["robot", "urdf"], "not XML"),
        (
            {"urdf": BIPED, "legs": {**BIPED_LEGS, "left": {**BIPED_LEGS["left"], "knee": "k"}}},
            ["robot", "legs", "left", "knee"],
            "not found",
        ),
        (
            {
                "urdf": BIPED,
                "legs": {**BIPED_LEGS, "right": {**BIPED_LEGS["right"], "hip": "right_hip_roll"}},
            },
            ["robot", "legs", "right", "hip"],
            "not parallel",
        ),
    ],
)
def test_an_unusable_urdf_is_a_422_naming_the_fault(
    http: httpx.Client, robot: dict[str, Any], loc: list[str], words: str
) -> None:
    for path in ("/v1/plan", "/v1/feasibility"):
        doc = assert_problem(http.post(path, json={**PAPER, "robot": robot}), 422, "invalid-robot")
        assert doc["errors"][0]["loc"] == loc and words in doc["errors"][0]["msg"]
    # a URDF object without its text is a validation error on robot.urdf
    doc = assert_problem(
        http.post("/v1/plan", json={**PAPER, "robot": {"legs": BIPED_LEGS}}),
        422,
        "validation-error",
    )
    assert doc["errors"] == [{"loc": ["robot", "urdf", "urdf"], "msg": "Field required"}]


# Bad input ---------------------------------------------------------------------------------------
# Raw JSON tokens (NaN and Infinity are not JSON, but Python's json module would accept them).
BAD_NUMBERS = [
    "NaN",
    "Infinity",
    "-Infinity",
    "1e308",
    "-1e308",
    "1e999",
    "true",
    "false",
    '"0.2"',
    "null",
    "[]",
    "{}",
]
_HRP2 = robot_to_dict(builtin_robots()["hrp2"])


def _requests_with(token: str) -> list[bytes]:
    """The paper request with ``token`` put, in turn, where each of several numbers goes."""
    robot = json.loads(json.dumps(_HRP2))
    robot.pop("notes")
    templates: list[dict[str, Any]] = []
    for field in ("height", "width", "distance"):
        templates.append({"obstacle": {**PAPER["obstacle"], field: "@X@"}})
    templates.append({**PAPER, "safety_margin": {"horizontal": "@X@"}})
    templates.append({**PAPER, "sample_time": "@X@"})
    templates.append({**PAPER, "refine": {"enabled": False, "max_wall_time": "@X@"}})
    templates.append({**PAPER, "gait": {"step_times": {"start": "@X@"}}})
    r1 = json.loads(json.dumps(robot))
    r1["links"]["trunk"]["mass"] = "@X@"
    r2 = json.loads(json.dumps(robot))
    r2["outlines"]["shank"][0][1] = "@X@"
    templates += [{**PAPER, "robot": r1}, {**PAPER, "robot": r2}]
    return [json.dumps(t).replace('"@X@"', token).encode() for t in templates]


@pytest.mark.parametrize("token", BAD_NUMBERS)
def test_bad_numbers_are_422_never_500(http: httpx.Client, token: str) -> None:
    bodies = _requests_with(token)
    for body in bodies:
        for path in ("/v1/plan", "/v1/feasibility"):
            r = http.post(path, content=body, headers={"content-type": "application/json"})
            doc = assert_problem(r, 422)
            # Schema violations, or (huge robot coordinates) the mechanism check.
            assert doc["type"].rsplit("/", 1)[1] in ("validation-error", "invalid-robot")
            assert doc["errors"] and all(set(e) == {"loc", "msg"} for e in doc["errors"])
            assert "NaN" not in r.text and "Infinity" not in r.text
    # The same requests as batch items: 200, one problem per item. NaN/Infinity make the
    # whole array invalid JSON, which is a 422 for the batch.
    batch = b"[" + b",".join(bodies) + b"]"
    r = http.post("/v1/plans", content=batch, headers={"content-type": "application/json"})
    if token in ("NaN", "Infinity", "-Infinity", "1e999"):
        assert_problem(r, 422, "validation-error")
    else:
        assert r.status_code == 200
        items = r.json()
        assert len(items) == len(bodies)
        assert all(i["status"] == 422 for i in items)


def test_bad_numbers_inside_an_otherwise_good_batch(http: httpx.Client) -> None:
    bad = _requests_with("true")[0]
    batch = b"[" + bad + b"," + json.dumps(TALL).encode() + b"," + bad + b"]"
    r = http.post("/v1/plans", content=batch)
    assert r.status_code == 200
    assert [i["status"] for i in r.json()] == [422, 422, 422]
    assert r.json()[1]["type"].endswith("/obstacle-infeasible")


@pytest.mark.parametrize(
    "body",
    [
        {},
        {"obstacle": {"height": 0.2, "width": 0.05}},
        {**PAPER, "unexpected": 1},
        {"obstacle": {**PAPER["obstacle"], "colour": "red"}},
        {"obstacle": {"height": 1e6, "width": 0.05, "distance": 1.0}},
        {"obstacle": {"height": -0.2, "width": 0.05, "distance": 1.0}},
        {**PAPER, "sample_time": 1e-9},
        {**PAPER, "robot": "asimo"},
        {**PAPER, "robot": 7},
        {**PAPER, "first_leg": "middle"},
        {
            **PAPER,
            "robot": {**_HRP2, "outlines": {**_HRP2["outlines"], "shank": [[0.0, 0.0]] * 100}},
        },
    ],
)
def test_invalid_requests_are_422(http: httpx.Client, body: dict[str, Any]) -> None:
    for path in ("/v1/plan", "/v1/feasibility"):
        assert_problem(http.post(path, json=body), 422, "validation-error")


def test_invalid_robot_mechanism_is_422(http: httpx.Client) -> None:
    robot = {**_HRP2, "name": "short-thigh", "thigh_length": 0.05}
    for path in ("/v1/plan", "/v1/feasibility"):
        doc = assert_problem(http.post(path, json={**PAPER, "robot": robot}), 422, "invalid-robot")
        assert doc["errors"]


def test_body_over_the_limit_is_413(http: httpx.Client) -> None:
    body = json.dumps({**PAPER, "pad": "x" * 70_000}).encode()
    assert_problem(http.post("/v1/plan", content=body), 413, "body-too-large")
    # Without Content-Length (chunked) the limit holds while reading.
    r = http.post("/v1/plan", content=iter([body[:40_000], body[40_000:]]))
    assert_problem(r, 413, "body-too-large")
    assert http.post("/v1/feasibility", json=PAPER).status_code == 200  # server fine after


def test_unknown_routes_and_methods_are_problems(http: httpx.Client) -> None:
    assert_problem(http.get("/v2/plan"), 404, "not-found")
    r = http.put("/v1/plan", json=PAPER)
    assert_problem(r, 405, "method-not-allowed")
    assert r.headers["allow"] == "POST"


def test_no_auth_configured_means_open(http: httpx.Client) -> None:
    assert http.get("/v1/robots").status_code == 200


# Operations ----------------------------------------------------------------------------------
def test_health_ready_metrics_docs(http: httpx.Client, paper_http: httpx.Response) -> None:
    assert http.get("/healthz").json() == {"status": "ok"}
    ready = http.get("/readyz").json()
    assert ready["ready"] is True and ready["ready_workers"] == 2
    text = http.get("/metrics").text
    assert 'stepover_http_requests_total{method="POST",route="/v1/plan",status="200"}' in text
    assert 'stepover_refinement_outcomes_total{status="not_requested"}' in text
    assert "stepover_http_request_duration_seconds_bucket" in text
    for path in ("/docs", "/redoc"):
        assert http.get(path).status_code == 200
    assert http.get("/openapi.json").json()["info"]["title"] == "stepover"


def test_healthz_stays_fast_while_the_pool_computes(
    http: httpx.Client, server: LocalServer
) -> None:
    stop = threading.Event()

    def load() -> None:
        with httpx.Client(base_url=server.url, timeout=60.0) as c:
            while not stop.is_set():
                c.post("/v1/plan", json=PAPER)

    threads = [threading.Thread(target=load) for _ in range(3)]
    for t in threads:
        t.start()
    try:
        time.sleep(0.5)
        latencies = []
        for _ in range(10):
            t0 = time.perf_counter()
            assert http.get("/healthz").status_code == 200
            latencies.append(time.perf_counter() - t0)
            time.sleep(0.05)
        in_flight = http.get("/readyz").json()["in_flight"]
    finally:
        stop.set()
        for t in threads:
            t.join()
    assert in_flight >= 1
    assert max(latencies) < 0.1, latencies


# Saturation, budget, auth (the tight server) ----------------------------------------------------
def test_auth_on(tight: LocalServer) -> None:
    with httpx.Client(base_url=tight.url, timeout=10.0) as c:
        r = c.post("/v1/plan", json=PAPER)
        assert_problem(r, 401, "unauthorized")
        assert r.headers["www-authenticate"].startswith("Bearer")
        assert_problem(c.get("/v1/robots", headers={"Authorization": "Bearer nope"}), 401)
        ok = {"Authorization": f"Bearer {KEY}"}
        assert c.get("/v1/robots", headers=ok).status_code == 200
        assert_problem(c.post("/v1/plan", json={}, headers=ok), 422)  # past auth, no pool
        for path in ("/healthz", "/readyz", "/metrics", "/docs", "/redoc", "/openapi.json"):
            assert c.get(path).status_code == 200, path


def test_saturation_503_budget_504_and_fast_health(tight: LocalServer) -> None:
    auth = {"Authorization": f"Bearer {KEY}"}
    results: dict[str, Any] = {}

    def slow() -> None:
        with httpx.Client(base_url=tight.url, timeout=30.0, headers=auth) as c:
            t0 = time.perf_counter()
            results["first"] = c.post("/v1/feasibility", json=PAPER)
            results["first_s"] = time.perf_counter() - t0

    with httpx.Client(base_url=tight.url, timeout=10.0, headers=auth) as c:
        worker = threading.Thread(target=slow)
        worker.start()
        time.sleep(0.3)  # the first request now holds the only slot
        t0 = time.perf_counter()
        r = c.post("/v1/feasibility", json=PAPER)
        took = time.perf_counter() - t0
        assert_problem(r, 503, "overloaded")
        assert r.headers["retry-after"] == "1"
        # At once: while the first request still holds the slot (not after it ended).
        assert "first" not in results
        health = []
        for _ in range(5):
            t0 = time.perf_counter()
            assert c.get("/healthz").status_code == 200
            health.append(time.perf_counter() - t0)
        worker.join()
        assert_problem(results["first"], 504, "time-budget-exceeded")
        assert results["first_s"] >= 0.9  # not before its 1 s budget
        print(
            f"\n503 in {took:.3f} s, /healthz in {max(health):.3f} s at most, "
            f"504 at {results['first_s']:.2f} s"
        )
        # The worker is still busy with the timed-out task: the slot is still taken.
        assert_problem(c.post("/v1/feasibility", json=PAPER), 503, "overloaded")
        for _ in range(50):
            if c.get("/readyz").json()["in_flight"] == 0:
                break
            time.sleep(0.05)
        assert c.get("/readyz").json()["in_flight"] == 0
        text = c.get("/metrics").text
        assert "stepover_rejected_saturated_total 2.0" in text
        assert 'route="/v1/feasibility",status="504"' in text


@pytest.mark.skipif(
    __import__("planner.optimisation.kernels", fromlist=["x"]).compiler() is None,
    reason="no C compiler: a worker does not wait for a cache it cannot fill",
)
def test_a_request_while_the_cache_fills_is_a_503_then_planned(tmp_path) -> None:
    """Issue 26, item 5: a worker whose cache of compiled node functions is being filled
    (by another process: this test holds the entry's lock) is not ready, and a request has
    a 503 with Retry-After at once, never a solver build inside its budget; once the lock
    is released the worker compiles them (or reads what the other process wrote), warms up
    and plans."""
    from planner.cache import locked
    from planner.optimisation.kernels import entry_for

    env = {"STEPOVER_WORKERS": "1", "STEPOVER_CACHE_DIR": str(tmp_path / "cache")}
    lock = locked(tmp_path / "cache", entry_for(tmp_path / "cache").payload.name)
    lock.__enter__()
    held = True
    try:
        with (
            LocalServer(env, wait_ready=False) as server,
            httpx.Client(base_url=server.url, timeout=60.0) as c,
        ):
            r = c.post("/v1/plan", json=PAPER)
            assert_problem(r, 503, "not-ready")
            assert r.headers["retry-after"] == "1"
            ready = c.get("/readyz")
            assert ready.status_code == 503 and ready.json()["ready_workers"] == 0
            lock.__exit__(None, None, None)
            held = False
            end = time.monotonic() + 180.0  # a compile on a busy 2-core machine: 5-20 s
            while c.get("/readyz").status_code != 200 and time.monotonic() < end:
                time.sleep(0.1)
            state = c.get("/readyz").json()
            assert state["ready_workers"] == 1 and state["interpreted_workers"] == 0, state
            r = c.post("/v1/plan", json=PAPER)
            assert r.status_code == 200, r.text[:300]
            assert r.json()["second_stage"]["build_time"] == 0.0  # built at warm-up
    finally:
        if held:
            lock.__exit__(None, None, None)
    assert list((tmp_path / "cache").glob("kernels-*.so"))
