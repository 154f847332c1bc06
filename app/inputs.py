"""Reading request bodies: strict JSON (no NaN/Infinity) into the planner's request model.

Python's json module accepts ``NaN`` and ``Infinity``; orjson does not, so a non-finite
number is a 422 before pydantic ever sees it (and can never be echoed back).
"""

from __future__ import annotations

from typing import Any

import orjson

from app.problems import invalid_body, invalid_json
from planner.answer.schemas import PlanRequest
from planner.api import parse_request
from planner.errors import Problem


def load_json(body: bytes) -> Any:
    if not body.strip():
        raise invalid_body("the request body is empty; send a JSON object")
    try:
        return orjson.loads(body)
    except orjson.JSONDecodeError as exc:
        raise invalid_json(str(exc)) from None


def parse_plan_request(body: bytes) -> PlanRequest:
    """The validated request, or a 422 :class:`Problem`."""
    return parse_request(_as_object(load_json(body)))


def _as_object(data: Any) -> Any:
    if not isinstance(data, dict):
        raise invalid_body("the request must be a JSON object")
    return data


def parse_batch(body: bytes, batch_max: int) -> list[PlanRequest | Problem]:
    """Each item validated on its own: a bad item becomes its problem, the rest still run.

    The batch as a whole is a 422 only if it is not a JSON array of 1..batch_max items."""
    data = load_json(body)
    if not isinstance(data, list):
        raise invalid_body("the batch must be a JSON array of plan requests")
    if not 1 <= len(data) <= batch_max:
        raise invalid_body(f"the batch must hold 1 to {batch_max} requests, got {len(data)}")
    out: list[PlanRequest | Problem] = []
    for item in data:
        try:
            out.append(parse_request(_as_object(item)))
        except Problem as p:
            out.append(p)
    return out
