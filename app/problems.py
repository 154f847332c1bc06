"""The service's own problem documents (RFC 9457), next to the planner's validation problems.

Framework-free so the pool workers and the CLI can build them too; :mod:`app.errors` turns
them into HTTP responses.
"""

from __future__ import annotations

from typing import Any

from planner.errors import Problem

PROBLEM_MEDIA_TYPE = "application/problem+json"

# Validation messages may quote what the client sent (an unknown robot name, say); capping
# them keeps a 64 KiB body from coming back as a larger error.
MAX_TEXT = 400


def _cap(text: str) -> str:
    return text if len(text) <= MAX_TEXT else text[: MAX_TEXT - 1] + "…"


def problem_document(p: Problem) -> dict[str, Any]:
    """``p.document()`` with long texts (detail, reason, error messages) shortened."""
    doc = p.document()
    for key in ("detail", "reason"):
        if isinstance(doc.get(key), str):
            doc[key] = _cap(doc[key])
    if isinstance(doc.get("errors"), list):
        doc["errors"] = [
            {**e, "msg": _cap(e["msg"])} if isinstance(e.get("msg"), str) else e
            for e in doc["errors"][:50]
        ]
    return doc


def invalid_body(msg: str) -> Problem:
    """A 422 about the body as a whole (loc [], as the planner's validation uses for it)."""
    # Same slug and title as planner.errors.validation_problem: one kind of error to clients.
    return Problem("validation-error", "Invalid request", 422, msg, [{"loc": [], "msg": msg}])


def invalid_json(msg: str) -> Problem:
    # orjson's message names a position, never the input, so it is safe to pass on.
    return invalid_body(f"invalid JSON: {msg}")


def internal_error() -> Problem:
    return Problem(
        "internal-error",
        "Internal server error",
        500,
        "the service failed to answer this request; the failure has been logged",
    )


def overloaded(retry_after_s: int) -> Problem:
    return Problem(
        "overloaded",
        "Service saturated",
        503,
        f"all planner workers are busy and the queue is full; retry in {retry_after_s} s",
    )


def worker_lost(retry_after_s: int) -> Problem:
    return Problem(
        "worker-lost",
        "Planner worker lost",
        503,
        "the planner worker running this request stopped (twice, or with no time left to "
        f"retry); nothing was wrong with the request: retry in {retry_after_s} s",
    )


def not_ready() -> Problem:
    return Problem("not-ready", "Service warming up", 503, "the planner workers are not warm yet")


def time_budget_exceeded(budget_s: float) -> Problem:
    return Problem(
        "time-budget-exceeded",
        "Time budget exceeded",
        504,
        f"the request did not finish within its time budget of {budget_s:g} s",
    )


def unauthorized() -> Problem:
    return Problem(
        "unauthorized",
        "Authentication required",
        401,
        "this service needs 'Authorization: Bearer <key>' on every /v1 call",
    )


def body_too_large(limit: int) -> Problem:
    return Problem(
        "body-too-large", "Request body too large", 413, f"the body limit is {limit} bytes"
    )


def http_problem(status: int, detail: str) -> Problem:
    """A problem for a plain HTTP status (404, 405, ...) raised by routing."""
    slug, title = _HTTP.get(status, ("http-error", "HTTP error"))
    return Problem(slug, title, status, detail)


_HTTP: dict[int, tuple[str, str]] = {
    400: ("bad-request", "Bad request"),
    401: ("unauthorized", "Authentication required"),
    404: ("not-found", "Not found"),
    405: ("method-not-allowed", "Method not allowed"),
    406: ("not-acceptable", "Not acceptable"),
    413: ("body-too-large", "Request body too large"),
    415: ("unsupported-media-type", "Unsupported media type"),
}
