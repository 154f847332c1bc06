"""A planner worker killed mid-request (issue 11): no 500, the survivors keep serving.

A real server (uvicorn, 2 pebble workers, the real planner, every task slowed by the
test-only STEPOVER_TEST_DELAY_S so that a kill lands mid-request) gets three concurrent
requests; one worker is killed with SIGKILL while both are busy. Every request still gets
200 (the lost one is retried once on the other worker or the replacement), /readyz shows the
replacement warming up while requests are served, then both workers again.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from app.localserver import LocalServer, spawned_workers

PAPER = {"obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0}}
DELAY_S = 1.5  # s, each task sleeps this long first: the window for the kill
REPLACEMENT_WARM_S = 180.0  # s, the longest wait for the replacement worker to be warm


@pytest.fixture(scope="module")
def server() -> Iterator[LocalServer]:
    env = {
        "STEPOVER_WORKERS": "2",
        "STEPOVER_QUEUE_DEPTH": "4",
        "STEPOVER_TEST_DELAY_S": str(DELAY_S),
        "STEPOVER_TIME_BUDGET_S": "60",
        "STEPOVER_WARM_REFINE": "false",
    }
    with LocalServer(env) as s:
        yield s


def test_a_killed_worker_costs_no_request(server: LocalServer) -> None:
    assert server.proc is not None
    before = spawned_workers(server.proc.pid)
    assert len(before) == 2, before
    results: dict[int, Any] = {}

    def client(i: int) -> None:
        with httpx.Client(base_url=server.url, timeout=60.0) as c:
            t0 = time.perf_counter()
            r = c.post("/v1/feasibility", json=PAPER)
            results[i] = (r.status_code, r.headers.get("retry-after"), time.perf_counter() - t0)

    threads = [threading.Thread(target=client, args=(i,)) for i in range(3)]
    for t in threads:
        t.start()
    with httpx.Client(base_url=server.url, timeout=60.0) as c:
        for _ in range(100):  # wait until both workers hold a task and one is queued
            if c.get("/readyz").json()["in_flight"] == 3:
                break
            time.sleep(0.02)
        time.sleep(0.3)
        t_kill = time.perf_counter()
        os.kill(before[0], signal.SIGKILL)
        # While the replacement warms up, the surviving worker keeps serving.
        states = []
        for _ in range(200):
            states.append(c.get("/readyz").json())
            if states[-1]["lost_tasks"] >= 1:
                break
            time.sleep(0.02)
        during = c.get("/readyz").json()
        served = c.post("/v1/feasibility", json=PAPER)
        served_during = c.get("/readyz").json()
        for t in threads:
            t.join()
        answered_s = time.perf_counter() - t_kill
        # The replacement's warm-up is the whole start-up's (25-30 s on 2 cores, sharing
        # them with the survivor's requests): wait by the clock, not by a count of polls.
        end = time.monotonic() + REPLACEMENT_WARM_S
        while True:
            after = c.get("/readyz").json()
            if after["ready_workers"] == 2 or time.monotonic() > end:
                break
            time.sleep(0.05)
        recovered_s = time.perf_counter() - t_kill
        metrics = c.get("/metrics").text
    print(
        f"\nkill -> all answered {answered_s:.2f} s, both workers warm again {recovered_s:.2f} s;"
        f" results {results}; readyz during {during}; after {after}"
    )
    assert sorted(results) == [0, 1, 2]
    assert [results[i][0] for i in range(3)] == [200, 200, 200], results
    assert during["lost_tasks"] == 1 and during["retried"] == 1 and during["restarts"] == 0
    # the request sent after the kill was answered, with the replacement not yet warm
    assert served.status_code == 200, served.text[:300]
    assert served_during["lost_tasks"] == 1
    assert after["ready_workers"] == 2 and after["restarts"] == 0
    now = spawned_workers(server.proc.pid)
    assert len(now) == 2 and before[0] not in now and before[1] in now  # replaced alone
    assert "stepover_pool_lost_tasks 1.0" in metrics
    assert 'status="500"' not in metrics
