"""The envelope routes: what a robot steps over, from its atlas (planner.memory).

``GET /v1/robots/{name}/envelope`` answers a built-in robot from the atlas the package
ships (milliseconds: no plan is made). ``POST /v1/envelope`` takes any robot (the
contract's model, or a URDF object) and answers from a sweep it starts
(planner.sweep): 202 with a job resource whose progress ``GET /v1/envelope/jobs/{id}``
reports, and whose envelope it gives once the sweep is done. A job's id is its robot
model's digest and grid: the same robot posted again is the same job, and after a
restart it resumes from the node files its sweep left (nothing is lost). One sweep runs
at a time, on Dask (``STEPOVER_SWEEP_WORKERS`` worker processes of a LocalCluster, or the
cluster of ``STEPOVER_SWEEP_SCHEDULER``), never in the planner's worker pool.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Annotated, Any, Literal

import orjson
from fastapi import APIRouter, Depends, Path, Query, Request
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from starlette.concurrency import run_in_threadpool
from starlette.responses import Response

from app.routes import require_api_key, service_of
from planner.answer.schemas import RobotModelIn, UrdfRobotIn
from planner.errors import Problem, validation_problem
from planner.memory.atlas import Atlas
from planner.memory.envelope import envelope, figure
from planner.memory.store import NoAtlas, builtin_atlas, read

MEDIA = {"png": "image/png", "svg": "image/svg+xml"}
ENVELOPE_REF = "#/components/schemas/EnvelopeRequest"  # (app.openapi adds the schema)
MAX_NODES = 600  # a posted grid's nodes, at most (the built-in grid has 289)

HorizontalQ = Annotated[
    float, Query(ge=0.0, le=0.2, description="safety margin on each side of the obstacle, m")
]
VerticalQ = Annotated[float, Query(ge=0.0, le=0.2, description="safety margin above it, m")]
FormatQ = Annotated[
    Literal["json", "png", "svg"], Query(description="json (default), or the plot as png or svg")
]


class Axis(BaseModel):
    model_config = ConfigDict(extra="forbid")
    first: float = Field(gt=0.0, le=1.0, description="m")
    last: float = Field(gt=0.0, le=1.0, description="m")
    step: float = Field(gt=0.005, le=1.0, description="m")


class EnvelopeRequest(BaseModel):
    """A robot whose envelope a sweep computes (its grid: the safety boundaries' heights
    and widths; by default the built-in robots' grid)."""

    model_config = ConfigDict(extra="forbid")
    robot: RobotModelIn | UrdfRobotIn = Field(
        description="the contract's robot model, or a URDF robot object (a built-in robot's "
        "envelope is GET /v1/robots/{name}/envelope, from the atlas it ships)"
    )
    heights: Axis | None = Field(default=None, description="boundary tops, m")
    widths: Axis | None = Field(default=None, description="boundary widths, m")


class JobDocument(BaseModel):
    id: str = Field(description="the job: the robot model's digest and the grid's")
    status: Literal["running", "queued", "done", "failed"] = Field(
        description="queued (behind another sweep), running, done (envelope given), failed"
    )
    done: int = Field(description="nodes planned (count)")
    total: int = Field(description="nodes in the grid (count)")
    href: str = Field(description="this resource")
    error: str | None = Field(default=None, description="failed: why")
    envelope: dict[str, Any] | None = Field(
        default=None, description="done: the envelope (as GET /v1/robots/{name}/envelope)"
    )


@dataclass
class Job:
    id: str
    total: int
    done: int = 0
    status: str = "queued"
    error: str | None = None
    path: str | None = None  # the atlas file, once done
    lock: threading.Lock = field(default_factory=threading.Lock)


class Jobs:
    """The service's sweeps: one at a time, in a background thread that waits on Dask."""

    def __init__(self, workers: int, scheduler: str | None) -> None:
        self.workers, self.scheduler = workers, scheduler
        self.jobs: dict[str, Job] = {}
        self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sweep")

    def start(self, build: Any) -> Job:  # build: planner.sweep.build.Build
        from planner.memory.store import atlas_file

        job_id = f"{build.digest[:16]}-{build.grid.key()}"
        job = self.jobs.get(job_id)
        if job is not None and job.status != "failed":
            return job
        job = Job(job_id, len(build.specs()))
        job.done = job.total - len(build.todo())
        self.jobs[job_id] = job
        out = atlas_file(f"{build.model.name}-{job_id}")

        def tick(done: int, total: int) -> None:
            job.done = done

        def run() -> None:
            from planner.sweep.build import build_atlas

            job.status = "running"
            try:
                build_atlas(build, out, self.workers, self.scheduler, tick, distributed=True)
                job.path, job.done, job.status = str(out), job.total, "done"
            except Exception as exc:  # the job says why; the service goes on
                job.status, job.error = "failed", f"{type(exc).__name__}: {exc}"

        self.pool.submit(run)
        return job


def jobs_of(request: Request) -> Jobs:
    state = request.app.state
    if not hasattr(state, "jobs"):
        s = service_of(request).settings
        state.jobs = Jobs(s.sweep_workers, s.sweep_scheduler)
    jobs: Jobs = state.jobs
    return jobs


def answer(atlas: Atlas, horizontal: float, vertical: float, fmt: str) -> Response:
    env = envelope(atlas, horizontal, vertical)
    if fmt == "json":
        return Response(orjson.dumps(env.document()), media_type="application/json")
    return Response(figure(env, fmt), media_type=MEDIA[fmt])


envelopes = APIRouter(prefix="/v1", dependencies=[Depends(require_api_key)], tags=["envelope"])
_PICTURES = {m: {"schema": {"type": "string", "format": "binary"}} for m in MEDIA.values()}


@envelopes.get(
    "/robots/{name}/envelope",
    summary="What a built-in robot steps over",
    description="For each obstacle width, the largest height the robot steps over "
    "executably (every limit kept, in 3-D) and, for each refused cell of its atlas, the "
    "limit that stops it; answered from the robot's atlas of solved problems, for any "
    "margins. `format=png|svg`: the plot.",
    responses={
        200: {"content": _PICTURES},
        404: {"description": "no built-in robot of that name, or no atlas for it"},
    },
)
def get_envelope(
    name: Annotated[str, Path(description="built-in model name: hrp2 or talos")],
    horizontal: HorizontalQ = 0.03,
    vertical: VerticalQ = 0.03,
    format: FormatQ = "json",
) -> Response:
    try:
        atlas = builtin_atlas(name)
    except NoAtlas as exc:
        raise Problem("atlas-not-found", "No envelope for this robot", 404, str(exc)) from None
    return answer(atlas, horizontal, vertical, format)


@envelopes.post(
    "/envelope",
    summary="Start the sweep of a robot's envelope",
    description="Any robot (the contract's model, or a URDF robot object): its atlas is "
    "swept in the background (planner.sweep, on Dask) and the 202's job resource reports "
    "its progress, then gives the envelope. The same robot posted again is the same job.",
    status_code=202,
    response_model=JobDocument,
    responses={422: {"description": "an invalid robot or grid"}},
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {"application/json": {"schema": {"$ref": ENVELOPE_REF}}},
        }
    },
)
async def post_envelope(request: Request) -> Response:
    # The body read raw and parsed strictly, as every body of the service (app.inputs): a
    # body that is not JSON, NaN included, is a 422 problem like any invalid field.
    try:
        body = EnvelopeRequest.model_validate_json(await request.body())
    except ValidationError as exc:
        raise validation_problem([dict(e) for e in exc.errors(include_input=False)]) from None
    return await run_in_threadpool(start_job, request, body)


def start_job(request: Request, body: EnvelopeRequest) -> Response:
    """The job of the posted robot and grid (the robot resolved here: a URDF's reduction
    takes about a second)."""
    from planner.robot.model import RobotModelError
    from planner.sweep.build import DEFAULT_GRID, Grid, build_for

    grid = DEFAULT_GRID
    if body.heights or body.widths:
        d = DEFAULT_GRID
        hs = (d.heights[0], d.heights[-1], round(d.heights[1] - d.heights[0], 6))
        ws = (d.widths[0], d.widths[-1], round(d.widths[1] - d.widths[0], 6))
        if body.heights:
            hs = (body.heights.first, body.heights.last, body.heights.step)
        if body.widths:
            ws = (body.widths.first, body.widths.last, body.widths.step)
        grid = Grid.spaced(hs, ws)
    if not grid.heights or not grid.widths or len(grid.heights) * len(grid.widths) > MAX_NODES:
        raise validation_problem(
            [{"loc": ("body", "heights"), "msg": f"1 to {MAX_NODES} nodes", "type": "value_error"}]
        )
    try:
        robot = body.robot.model_dump(exclude_none=True, mode="json")
        build = build_for(robot, grid)
    except ValidationError as exc:
        errors = [dict(e) for e in exc.errors(include_input=False)]
        raise validation_problem(errors) from None
    except RobotModelError as exc:
        from planner.errors import invalid_robot

        raise invalid_robot(exc.loc, exc.msg) from None
    job = jobs_of(request).start(build)
    doc = job_document(job)
    return Response(
        orjson.dumps(doc),
        status_code=202,
        media_type="application/json",
        headers={"Location": doc["href"]},
    )


def job_document(job: Job, env: dict[str, Any] | None = None) -> dict[str, Any]:
    return {
        "id": job.id,
        "status": job.status,
        "done": job.done,
        "total": job.total,
        "href": f"/v1/envelope/jobs/{job.id}",
        "error": job.error,
        "envelope": env,
    }


@envelopes.get(
    "/envelope/jobs/{job_id}",
    summary="A sweep's progress, then its envelope",
    response_model=JobDocument,
    responses={200: {"content": _PICTURES}, 404: {"description": "no such job"}},
)
def get_job(
    request: Request,
    job_id: Annotated[str, Path(description="the id POST /v1/envelope gave")],
    horizontal: HorizontalQ = 0.03,
    vertical: VerticalQ = 0.03,
    format: FormatQ = "json",
) -> Response:
    job = jobs_of(request).jobs.get(job_id)
    if job is None:
        raise Problem("job-not-found", "No such job", 404, f"no envelope job {job_id!r}")
    atlas = None if job.path is None else read(FilePath(job.path))
    if atlas is not None and format != "json":
        return answer(atlas, horizontal, vertical, format)
    env = None if atlas is None else envelope(atlas, horizontal, vertical).document()
    return Response(orjson.dumps(job_document(job, env)), media_type="application/json")
