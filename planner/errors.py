"""Problem details (RFC 9457) shared by the CLI and the HTTP service.

The core raises these; the boundaries render them as ``application/problem+json``
(HTTP) or on stderr with exit status 2 (CLI). Nothing here knows about HTTP frameworks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

PROBLEM_BASE = "https://stepover.dev/problems/"


@dataclass
class Problem(Exception):
    """An error a client can act on; ``type`` ends with a stable slug."""

    slug: str
    title: str
    status: int
    detail: str
    errors: list[dict[str, Any]] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    def __str__(self) -> str:
        return f"{self.title}: {self.detail}"

    def document(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "type": PROBLEM_BASE + self.slug,
            "title": self.title,
            "status": self.status,
            "detail": self.detail,
        }
        if self.errors:
            doc["errors"] = self.errors
        doc.update(self.extra)
        return doc


def validation_problem(errors: list[dict[str, Any]]) -> Problem:
    """422 from pydantic-style errors; never echoes the (possibly non-finite) input."""
    clean = [{"loc": [p for p in e.get("loc", ())], "msg": str(e.get("msg", ""))} for e in errors]
    detail = "; ".join(f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in clean[:5])
    return Problem("validation-error", "Invalid request", 422, detail or "invalid request", clean)


def invalid_robot(loc: tuple[Any, ...], msg: str) -> Problem:
    # The same loc shape as validation errors: from the request's root ("robot", ...).
    loc_list = ["robot", *[p for p in loc if p != "robot"]]
    return Problem(
        "invalid-robot",
        "Robot model is not a valid mechanism",
        422,
        f"{'.'.join(str(p) for p in loc_list)}: {msg}",
        [{"loc": loc_list, "msg": msg}],
    )


def infeasible(reason: str, **extra: Any) -> Problem:
    return Problem(
        "obstacle-infeasible",
        "Obstacle cannot be stepped over",
        422,
        reason,
        extra={"reason": reason, **{k: v for k, v in extra.items() if _finite(v)}},
    )


def _finite(v: Any) -> bool:
    return not isinstance(v, float) or math.isfinite(v)
