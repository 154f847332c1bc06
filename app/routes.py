"""The HTTP routes: thin adapters from requests to :class:`app.service.Service` calls.

Request bodies are read raw and parsed by :mod:`app.inputs` (strict JSON, then the planner's
strict model), not by FastAPI, so the API and the CLI share one validation path and one
error shape. Responses are the worker's bytes, encoded with orjson; the response models given
here only document the shape in OpenAPI.
"""

from __future__ import annotations

import hmac
import re
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, Path, Query, Request
from pydantic import BaseModel, Field
from starlette.responses import Response

from app.errors import HTTPProblem, problem_response
from app.inputs import parse_batch, parse_plan_request
from app.metrics import CONTENT_TYPE as METRICS_CONTENT_TYPE
from app.problems import not_ready, unauthorized
from app.render import to_json
from app.service import Service
from app.worker import Outcome
from planner.answer.document import (
    FeasibilityDocument,
    PlanDocument,
    ProblemDocument,
    RobotDocument,
)
from planner.errors import Problem
from planner.robot.builtin import builtin_names, builtin_robots, unavailable_builtins
from planner.robot.model import robot_to_dict

# Marks which routes take a PlanRequest body / a batch body; app.openapi fills in the schema.
PLAN_BODY = "x-stepover-body"


def service_of(request: Request) -> Service:
    svc: Service = request.app.state.service
    return svc


async def require_api_key(request: Request) -> None:
    """With STEPOVER_API_KEY set, every /v1 call needs ``Authorization: Bearer <key>``."""
    key = service_of(request).settings.api_key
    if key is None:
        return
    scheme, _, token = request.headers.get("authorization", "").partition(" ")
    # compare_digest: the comparison time must not reveal how much of the key matched.
    if scheme.lower() != "bearer" or not hmac.compare_digest(
        token.strip().encode(), key.get_secret_value().encode()
    ):
        raise HTTPProblem(unauthorized(), {"WWW-Authenticate": 'Bearer realm="stepover"'})


_TOKEN = re.compile(r"[^A-Za-z0-9_-]")


def outcome_response(out: Outcome) -> Response:
    headers = {}
    if out.retry_after_s is not None:
        headers["Retry-After"] = str(out.retry_after_s)
    if out.timings_ms:
        # Server-Timing (shown by browser dev tools) carries the timings even when the body
        # leaves them out (?timings=false).
        headers["Server-Timing"] = ", ".join(
            f"{_TOKEN.sub('_', k)};dur={v:.3f}" for k, v in out.timings_ms.items()
        )
    return Response(out.body, status_code=out.status, media_type=out.media_type, headers=headers)


FormatQ = Annotated[
    Literal["json", "csv", "png", "svg", "gif"],
    Query(
        alias="format",
        description="json: the plan document; csv: the trajectory only, one row per sample, "
        "a header row naming each column with its unit; png, svg: the `stepover plot` figure "
        "(legs over the obstacle, ZMP and CoG against time); gif: the crossing animated in "
        "real time (10 frames per second, looping)",
    ),
]
TimingsQ = Annotated[
    Literal["true", "false"],
    Query(
        description="false: diagnostics.timings_ms is sent empty, making the response bytes a "
        "pure function of the request (the timings still come in the Server-Timing header)",
    ),
]

_COMMON_ERRORS: dict[int | str, dict[str, Any]] = {
    401: {"description": "missing or wrong API key (only when the service has one)"},
    413: {"description": "request body over the size limit"},
    422: {
        "description": "invalid input, an invalid robot mechanism, or (POST /v1/plan) an "
        "obstacle that cannot be stepped over (type ending in /obstacle-infeasible)"
    },
    500: {"description": "the service's own fault (logged); never caused by the input"},
    503: {
        "description": "workers still warming up, or all busy and the queue full; retry "
        "after Retry-After seconds"
    },
    504: {"description": "the request exceeded its time budget"},
}


def _errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    return {c: _COMMON_ERRORS[c] for c in codes}


v1 = APIRouter(prefix="/v1", dependencies=[Depends(require_api_key)], tags=["planning"])


@v1.post(
    "/plan",
    summary="Plan a step over an obstacle",
    description="The whole-body step-over motion for one request: footholds, the sampled "
    "trajectory (joint positions, ZMP, CoG, joint angles) and diagnostics. An obstacle that "
    "cannot be stepped over is a 422 problem whose `reason` says why.",
    response_model=PlanDocument,
    responses={
        200: {
            "content": {
                "text/csv": {"schema": {"type": "string"}},
                **{
                    media: {"schema": {"type": "string", "format": "binary"}}
                    for media in ("image/png", "image/svg+xml", "image/gif")
                },
            }
        },
        **_errors(401, 413, 422, 500, 503, 504),
    },
    openapi_extra={PLAN_BODY: "single"},
)
async def post_plan(
    request: Request, fmt: FormatQ = "json", timings: TimingsQ = "true"
) -> Response:
    svc = service_of(request)
    req = parse_plan_request(await request.body())
    out = await svc.run("plan", req, svc.options(fmt, timings == "true"))
    return outcome_response(out)


@v1.post(
    "/feasibility",
    summary="Check whether an obstacle can be stepped over (fast)",
    description="The double-support straddle check only, without a trajectory. Answers 200 "
    "with `feasible: false` and a `reason` for an obstacle that cannot be stepped over.",
    response_model=FeasibilityDocument,
    responses=_errors(401, 413, 422, 500, 503, 504),
    openapi_extra={PLAN_BODY: "single"},
)
async def post_feasibility(request: Request) -> Response:
    svc = service_of(request)
    req = parse_plan_request(await request.body())
    return outcome_response(await svc.run("feasibility", req, svc.options()))


@v1.post(
    "/plans",
    summary="Plan several requests (batch)",
    description="A JSON array of plan requests; the answer is an array in the same order, "
    "each item either a plan document or the problem document for that item (an invalid or "
    "infeasible item, or one that ran out of the batch's time budget) - one bad item does "
    "not sink the batch. The batch shares one time budget and runs as many items at once "
    "as there are free workers.",
    response_model=list[PlanDocument | ProblemDocument],
    responses=_errors(401, 413, 422, 500, 503),
    openapi_extra={PLAN_BODY: "batch"},
)
async def post_plans(request: Request, timings: TimingsQ = "true") -> Response:
    svc = service_of(request)
    items = parse_batch(await request.body(), svc.settings.batch_max)
    outs = await svc.batch(items, svc.options("json", timings == "true"))
    # Splice the workers' bytes: re-parsing megabytes of plans only to re-encode them is waste.
    return Response(b"[" + b",".join(o.body for o in outs) + b"]", media_type="application/json")


class RobotsDocument(BaseModel):
    robots: list[RobotDocument] = Field(description="the built-in models this install serves")
    unavailable: dict[str, str] = Field(
        description="built-ins this install cannot serve, with what they need (e.g. talos: "
        "pip install 'stepover[robots]')"
    )


@v1.get(
    "/robots",
    summary="List the built-in robot models",
    description="HRP-2 is always built in; Talos is reduced from the URDF of the "
    "`example-robot-data` package and needs the optional extra `pip install "
    "'stepover[robots]'`: without it, it is listed under `unavailable`.",
    response_model=RobotsDocument,
    responses=_errors(401),
)
async def get_robots() -> Response:
    robots = builtin_robots()
    return Response(
        to_json(
            {
                "robots": [robot_to_dict(robots[n]) for n in sorted(robots)],
                "unavailable": unavailable_builtins(),
            }
        ),
        media_type="application/json",
    )


@v1.get(
    "/robots/{name}",
    summary="One built-in robot model",
    response_model=RobotDocument,
    responses={
        **_errors(401),
        404: {
            "description": "no built-in robot of that name, or one this install cannot serve "
            "(type ending in /robot-unavailable: it needs the robots extra)"
        },
    },
)
async def get_robot(
    name: Annotated[str, Path(description="built-in model name: hrp2 or talos")],
) -> Response:
    why = unavailable_builtins().get(name)
    if why is not None:
        raise Problem(
            "robot-unavailable",
            "Robot not available in this install",
            404,
            f"the built-in robot {name!r} {why}",
        )
    if name not in builtin_names():
        raise Problem(
            "robot-not-found",
            "Robot not found",
            404,
            f"no built-in robot of that name; built-in: {', '.join(builtin_names())}",
        )
    return Response(to_json(robot_to_dict(builtin_robots()[name])), media_type="application/json")


ops = APIRouter(tags=["operations"])


@ops.get("/healthz", summary="Liveness: the server answers", response_model=dict[str, str])
async def healthz() -> Response:
    # Deliberately touches nothing but the event loop, so it answers while the pool is busy.
    return Response(b'{"status":"ok"}', media_type="application/json")


@ops.get(
    "/readyz",
    summary="Readiness: every planner worker is warm (gains computed, solvers built)",
    response_model=dict[str, bool | int],
    responses={503: {"description": "workers still warming up"}},
)
async def readyz(request: Request) -> Response:
    state = service_of(request).readiness()
    if not state["ready"]:
        p = not_ready()
        p.extra.update({k: v for k, v in state.items() if k != "ready"})
        return problem_response(p, {"Retry-After": "1"})
    return Response(to_json(state), media_type="application/json")


@ops.get(
    "/metrics",
    summary="Prometheus metrics",
    response_class=Response,
    responses={200: {"content": {METRICS_CONTENT_TYPE: {"schema": {"type": "string"}}}}},
)
async def metrics(request: Request) -> Response:
    svc = service_of(request)
    svc.metrics.in_flight.set(svc.pool.in_flight)
    svc.metrics.ready_workers.set(svc.pool.ready_workers)
    svc.metrics.lost_tasks.set(svc.pool.lost_tasks)
    return Response(svc.metrics.render(), media_type=METRICS_CONTENT_TYPE)
