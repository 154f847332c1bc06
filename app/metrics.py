"""Prometheus metrics of one app: request counts and latencies by route, planner outcomes.

Each app owns its registry (no process-global default registry), so tests can build many
apps in one process. Labels use the route *template* (``/v1/robots/{name}``), never the raw
path, so a scanner requesting random URLs cannot blow up the label cardinality.
"""

from __future__ import annotations

import time
from typing import Any

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest
from starlette.types import ASGIApp, Message, Receive, Scope, Send

CONTENT_TYPE = "text/plain; version=0.0.4; charset=utf-8"

# Planning takes tens of milliseconds to seconds; a refinement up to its budget
# (max_wall_time <= 60 s; about 0.4 s on the paper's case), plus a ~3 s solver build
# on a worker's first refinement.
_BUCKETS = (0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0)


class Metrics:
    def __init__(self) -> None:
        self.registry = CollectorRegistry(auto_describe=True)
        self.requests = Counter(
            "stepover_http_requests",
            "HTTP requests by route template, method and status",
            ["route", "method", "status"],
            registry=self.registry,
        )
        self.latency = Histogram(
            "stepover_http_request_duration_seconds",
            "HTTP request latency by route template and method",
            ["route", "method"],
            buckets=_BUCKETS,
            registry=self.registry,
        )
        self.refinement = Counter(
            "stepover_refinement_outcomes",
            "Solver outcomes: refinement.status of every plan computed",
            ["status"],
            registry=self.registry,
        )
        self.planner = Counter(
            "stepover_planner_outcomes",
            "Planner task outcomes: 'ok' or the problem slug",
            ["kind", "outcome"],
            registry=self.registry,
        )
        self.rejected = Counter(
            "stepover_rejected_saturated",
            "Requests answered 503 because the pool was saturated",
            registry=self.registry,
        )
        self.in_flight = Gauge(
            "stepover_pool_in_flight",
            "Admitted planner tasks (running or queued)",
            registry=self.registry,
        )
        self.ready_workers = Gauge(
            "stepover_pool_ready_workers",
            "Planner workers that finished warming up",
            registry=self.registry,
        )
        self.lost_tasks = Gauge(
            "stepover_pool_lost_tasks",
            "Task attempts lost with their worker (died) since start; each retried once",
            registry=self.registry,
        )

    def render(self) -> bytes:
        return generate_latest(self.registry)


def _route_label(scope: Scope) -> str:
    route: Any = scope.get("route")
    path = getattr(route, "path", None)
    return path if isinstance(path, str) else "unmatched"


class MetricsMiddleware:
    """Pure ASGI middleware (no BaseHTTPMiddleware: it would add a task per request)."""

    def __init__(self, app: ASGIApp, metrics: Metrics) -> None:
        self.app = app
        self.metrics = metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status = 500  # if the app raises before answering, the error middleware sends 500

        async def send_wrapper(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = int(message["status"])
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        finally:
            route, method = _route_label(scope), scope.get("method", "")
            self.metrics.requests.labels(route, method, str(status)).inc()
            self.metrics.latency.labels(route, method).observe(time.perf_counter() - start)
