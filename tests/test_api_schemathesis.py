"""Property-based API tests with schemathesis against the app's own OpenAPI document.

A real server (uvicorn, process pool, real planner) is fuzzed with every schemathesis check,
a fixed seed and a bounded number of examples per operation. Two adjustments:

- positive_data_acceptance also accepts 422: a schema-valid request can still describe an
  obstacle that cannot be stepped over, or a robot model that is not a valid mechanism
  (the contract makes both 422s);
- to keep the run time bounded, valid requests keep the Ipopt refinement as generated
  (enabled or not, any step times: issue 11 found a 500 only with it on) but with its wall
  time cut to MAX_REFINE_S, valid batches are cut to 3 items, and the coverage phase (which
  max-examples does not bound) generates invalid data only.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck

from app.localserver import LocalServer
from app.main import create_app
from app.settings import defaults

SEED = 20240613
MAX_EXAMPLES = 30
MAX_BATCH = 3
MAX_REFINE_S = 1.0  # s, the refinement wall time of valid requests (the schema allows 60)

CONFIG = {
    "seed": SEED,
    "suppress-health-check": [
        h.name
        for h in (HealthCheck.too_slow, HealthCheck.filter_too_much, HealthCheck.data_too_large)
    ],
    "generation": {"max-examples": MAX_EXAMPLES, "database": "none"},
    # The coverage phase enumerates boundary values and is not bounded by max-examples;
    # restricted to invalid data it stays cheap (answered before the planner runs), while
    # valid data comes from the examples and the bounded fuzzing phase.
    "phases": {"coverage": {"generation": {"mode": "negative"}}},
    # /v1/feasibility shares /v1/plan's request examples; running them twice through the
    # real planner costs seconds each and tests nothing new.
    # POST /v1/envelope with a valid robot starts a sweep of hundreds of plans in the
    # background (tests/test_api_envelope.py runs one of two nodes): invalid data only.
    "operations": [
        {"include-path": "/v1/feasibility", "phases": {"examples": {"enabled": False}}},
        {
            "include-path": "/v1/envelope",
            "include-method": "POST",
            "phases": {"examples": {"enabled": False}, "fuzzing": {"enabled": False}},
        },
    ],
    "checks": {
        "positive_data_acceptance": {
            "expected-statuses": ["2xx", "3xx", "401", "403", "404", "409", "422", "429", "5xx"]
        },
    },
}


@pytest.fixture(scope="module")
def live() -> Iterator[LocalServer]:
    env = {"STEPOVER_WORKERS": "2", "STEPOVER_TIME_BUDGET_S": "120", "STEPOVER_WARM_REFINE": "0"}
    with LocalServer(env) as s:
        yield s


def _bounded(body: Any) -> Any:
    """A schema-valid body made cheaper: refinement wall time at most MAX_REFINE_S, batches
    cut to MAX_BATCH items, the limits only reported (the second stage takes seconds per
    plan and a solver build per new set of step times; tests/test_executable.py covers it)."""
    body = copy.deepcopy(body)  # a generated body can be the spec's own example object
    if isinstance(body, list):
        body = body[:MAX_BATCH]
    for item in body if isinstance(body, list) else [body]:
        if isinstance(item, dict) and "obstacle" in item:
            item["limits"] = "report"
        refine = item.get("refine") if isinstance(item, dict) else None
        if isinstance(refine, dict):
            refine["max_wall_time"] = min(refine.get("max_wall_time", 5.0), MAX_REFINE_S)
    return body


# The document the app generates (the same one the live server serves, and the committed
# openapi/openapi.json: test_api_unit checks both). Built in-process at import so that pytest
# can parametrize over its operations; schemathesis's fixture-based lazy loading does not
# work with this pytest version (it reads the removed Function._nodeid).
schema = schemathesis.openapi.from_dict(
    create_app(defaults()).openapi(), config=schemathesis.Config.from_dict(CONFIG)
)


@schema.parametrize()
def test_api_conforms_to_its_openapi(case: Any, live: LocalServer) -> None:
    if case.meta is not None and case.meta.generation.mode.is_positive:
        # Only valid data is trimmed, and it stays valid: an invalid body must stay invalid.
        case.body = _bounded(case.body)
    case.call_and_validate(base_url=live.url, timeout=180)
