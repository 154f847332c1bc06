"""Exception handlers: every error leaves the service as application/problem+json.

The default FastAPI handlers are replaced because they answer with their own JSON shape and
because the default validation handler echoes inputs back (a NaN input then turns a 422
into a 500 when the response cannot be encoded).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.responses import Response

from app.problems import PROBLEM_MEDIA_TYPE, http_problem, internal_error, problem_document
from app.render import to_json
from planner.errors import Problem, validation_problem

log = logging.getLogger("stepover.app")


class HTTPProblem(Exception):
    """Raise from a route to answer with a problem document and extra headers."""

    def __init__(self, problem: Problem, headers: Mapping[str, str] | None = None) -> None:
        super().__init__(problem.detail)
        self.problem = problem
        self.headers = dict(headers or {})


def problem_response(problem: Problem, headers: Mapping[str, str] | None = None) -> Response:
    return Response(
        to_json(problem_document(problem)),
        status_code=problem.status,
        media_type=PROBLEM_MEDIA_TYPE,
        headers=dict(headers or {}),
    )


async def _on_problem(_: Request, exc: Exception) -> Response:
    assert isinstance(exc, Problem)
    return problem_response(exc)


async def _on_http_problem(_: Request, exc: Exception) -> Response:
    assert isinstance(exc, HTTPProblem)
    return problem_response(exc.problem, exc.headers)


async def _on_http_exception(_: Request, exc: Exception) -> Response:
    assert isinstance(exc, StarletteHTTPException)
    # Keep the exception's headers: a 405 must say which methods are allowed (Allow).
    return problem_response(http_problem(exc.status_code, str(exc.detail)), exc.headers)


async def _on_validation_error(_: Request, exc: Exception) -> Response:
    assert isinstance(exc, RequestValidationError)
    # Query/path parameters (FastAPI validates those itself); include_input is not offered
    # here, and validation_problem copies only loc and msg.
    return problem_response(validation_problem(list(exc.errors())))


async def _on_unexpected(request: Request, exc: Exception) -> Response:
    log.error("unhandled error on %s %s", request.method, request.url.path, exc_info=exc)
    return problem_response(internal_error())


def install(app: FastAPI) -> None:
    app.add_exception_handler(Problem, _on_problem)
    app.add_exception_handler(HTTPProblem, _on_http_problem)
    app.add_exception_handler(StarletteHTTPException, _on_http_exception)
    app.add_exception_handler(RequestValidationError, _on_validation_error)
    app.add_exception_handler(Exception, _on_unexpected)
