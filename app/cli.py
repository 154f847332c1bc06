"""The ``stepover`` command: run the service, or plan from the shell.

    stepover serve [--host H] [--port P] [--workers N]
    stepover plan REQUEST.json|- [--format json|csv] [--no-timings]
    stepover feasibility REQUEST.json|-
    stepover plot REQUEST.json|- -o plan.png|plan.svg|plan.gif
    stepover robot ROBOT.urdf --legs LEGS.json      (print the reduced robot model)
    stepover atlas build --robot NAME [--workers N] [--scheduler tcp://HOST:PORT]
    stepover envelope --robot NAME [--format json|png|svg]   (app.cli_atlas)

``--robot-urdf ROBOT.urdf`` (plan, feasibility, plot) takes the robot from a URDF file: the
request's ``robot`` is then the URDF object of the API without its ``urdf`` text (the leg
joint names and options), and meshes are read relative to the file (``package://NAME/...``
from the file's directory or any directory above it). The robot is reduced once and the
request carries the full model from then on, as if it had been sent.

``plan`` and ``feasibility`` take the same request as the API and print the same document;
for bad input they exit with status 2 and print the API's problem document on stderr. The
CLI lives in ``app`` (not ``planner``) because it can start the FastAPI server, and the planner
must never import FastAPI.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import BinaryIO

EXIT_OK, EXIT_SERVER_FAULT, EXIT_BAD_INPUT = 0, 1, 2


LOG_FORMAT = "%(asctime)s %(levelname)s %(name)s[%(process)d]: %(message)s"


def _serve(args: argparse.Namespace) -> int:
    import logging

    import uvicorn

    # uvicorn configures only its own loggers; the service's (stepover.*) go to the root.
    logging.basicConfig(level=args.log_level.upper(), format=LOG_FORMAT)

    from app.main import create_app
    from app.settings import Settings

    overrides = {"workers": args.workers} if args.workers is not None else {}
    settings = Settings(**overrides)
    uvicorn.run(
        create_app(settings),
        host=args.host,
        port=args.port,
        log_level=args.log_level,
        # The service keeps no state, so a restart loses nothing; still let in-flight plans
        # finish on SIGTERM before the pool goes down.
        timeout_graceful_shutdown=int(settings.time_budget_s) + 1,
    )
    return EXIT_OK


def _read(path: str, stdin: BinaryIO) -> bytes:
    if path == "-":
        return stdin.read()
    with open(path, "rb") as f:
        return f.read()


def _mesh_dirs(path: str) -> list[str]:
    """The URDF's directory and every one above it: where relative and ``package://``
    mesh paths may resolve."""
    import os

    here = os.path.dirname(os.path.abspath(path))
    out = [here]
    while os.path.dirname(here) != here:
        here = os.path.dirname(here)
        out.append(here)
    return out


def _urdf_robot(urdf_path: str, spec: object) -> dict[str, object]:
    """The full robot model (contract JSON) reduced from a URDF file and the URDF object
    ``spec`` (its ``urdf`` text is taken from the file); raises Problem."""
    from pydantic import ValidationError

    from planner.answer.schemas import UrdfRobotIn, resolve_robot
    from planner.errors import invalid_robot, validation_problem
    from planner.robot.model import RobotModelError, robot_to_dict

    try:
        with open(urdf_path, encoding="utf-8") as f:
            xml = f.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise invalid_robot(("urdf",), f"cannot read {urdf_path}: {exc}") from None
    if not isinstance(spec, dict):
        raise invalid_robot((), "with --robot-urdf, robot must be an object naming the legs")
    try:
        robot_in = UrdfRobotIn.model_validate({**spec, "urdf": xml})
    except ValidationError as exc:
        errors = [{**e, "loc": ("robot", *e["loc"])} for e in exc.errors(include_input=False)]
        raise validation_problem(errors) from None
    try:
        return robot_to_dict(resolve_robot(robot_in, _mesh_dirs(urdf_path)))
    except RobotModelError as exc:
        raise invalid_robot(exc.loc, exc.msg) from None


def _request_body(args: argparse.Namespace) -> bytes:
    """The request bytes, with ``--robot-urdf`` turned into the full robot model."""
    body = _read(args.request, sys.stdin.buffer)
    urdf = getattr(args, "robot_urdf", None)
    if urdf is None:
        return body
    import orjson

    from app.inputs import load_json
    from app.problems import invalid_body

    data = load_json(body)
    if not isinstance(data, dict):
        raise invalid_body("the request must be a JSON object")
    data["robot"] = _urdf_robot(urdf, data.get("robot", {}))
    return orjson.dumps(data)


def _compute(args: argparse.Namespace, kind: str) -> int:
    from app.inputs import parse_plan_request
    from app.worker import Format, Options, Outcome, compute
    from planner.errors import Problem

    try:
        body = _request_body(args)
    except OSError as exc:
        print(f"stepover: cannot read {args.request}: {exc.strerror}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Problem as p:
        return _fail(p)
    try:
        req = parse_plan_request(body)
    except Problem as p:
        out = Outcome.of_problem(p)
    else:
        import planner.api

        planner.api.keep_freed_memory()  # one plan too reuses what it frees (0.3 s of 1)
        fmt: Format = "csv" if getattr(args, "format", "json") == "csv" else "json"
        timings = not getattr(args, "no_timings", False)
        out = compute("plan" if kind == "plan" else "feasibility", req, Options(fmt, timings))
    stream = sys.stdout.buffer if out.status == 200 else sys.stderr.buffer
    stream.write(out.body if out.body.endswith(b"\n") else out.body + b"\n")
    stream.flush()
    if out.status == 200:
        return EXIT_OK
    return EXIT_BAD_INPUT if out.status < 500 else EXIT_SERVER_FAULT


def _fail(p: object) -> int:
    import planner

    sys.stderr.buffer.write(planner.dumps(p.document()) + b"\n")  # type: ignore[attr-defined]
    return EXIT_BAD_INPUT


def _robot(args: argparse.Namespace) -> int:
    import json

    import planner
    from planner.errors import Problem

    try:
        with open(args.legs, encoding="utf-8") as f:
            spec = json.load(f)
        model = _urdf_robot(args.urdf, spec)
    except OSError as exc:
        print(f"stepover: cannot read {args.legs}: {exc.strerror}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except json.JSONDecodeError as exc:
        print(f"stepover: {args.legs} is not JSON: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Problem as p:
        return _fail(p)
    sys.stdout.buffer.write(planner.dumps(model) + b"\n")
    return EXIT_OK


URDF_HELP = (
    "take the robot from this URDF file (the request's robot: the leg joint names and options, "
    "without urdf); meshes are read relative to it"
)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="stepover", description="Plan a humanoid robot's dynamic step over an obstacle."
    )
    sub = p.add_subparsers(dest="command", required=True)

    serve = sub.add_parser("serve", help="run the HTTP service")
    serve.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    serve.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    serve.add_argument(
        "--workers",
        type=int,
        default=None,
        help="planner processes (default: STEPOVER_WORKERS or the number of CPUs)",
    )
    serve.add_argument(
        "--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"]
    )
    serve.set_defaults(run=_serve)

    plan = sub.add_parser("plan", help="print the plan document for a request")
    plan.add_argument("request", help="request JSON file, or - for stdin")
    plan.add_argument("--format", choices=["json", "csv"], default="json")
    plan.add_argument(
        "--no-timings",
        action="store_true",
        help="leave diagnostics.timings_ms empty (output then depends on the request only)",
    )
    plan.add_argument("--robot-urdf", metavar="PATH", help=URDF_HELP)
    plan.set_defaults(run=lambda a: _compute(a, "plan"))

    feas = sub.add_parser("feasibility", help="print whether the obstacle can be stepped over")
    feas.add_argument("request", help="request JSON file, or - for stdin")
    feas.add_argument("--robot-urdf", metavar="PATH", help=URDF_HELP)
    feas.set_defaults(run=lambda a: _compute(a, "feasibility"))

    plot = sub.add_parser(
        "plot", help="draw a plan: legs over the obstacle, ZMP and CoG; or animate it (.gif)"
    )
    plot.add_argument("request", help="request JSON file, or - for stdin")
    plot.add_argument(
        "-o", "--output", required=True, help="picture file (.png, .svg, or .gif: animated)"
    )
    plot.add_argument("--robot-urdf", metavar="PATH", help=URDF_HELP)
    plot.set_defaults(run=_plot)

    robot = sub.add_parser("robot", help="print the planar robot model reduced from a URDF")
    robot.add_argument("urdf", help="the URDF file")
    robot.add_argument(
        "--legs",
        required=True,
        help="JSON file: the API's URDF robot object without urdf (legs: each leg's hip, knee "
        "and ankle pitch joint names; optional trunk_link, reference_posture, ...)",
    )
    robot.set_defaults(run=_robot)

    from app.cli_atlas import add_parsers

    add_parsers(sub)
    return p


def _plot(args: argparse.Namespace) -> int:
    import planner
    from app.render import to_picture
    from planner.errors import Problem

    try:
        body = _request_body(args)
        doc = planner.plan(body).document()
    except OSError as exc:
        print(f"stepover: cannot read {args.request}: {exc.strerror}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Problem as p:
        sys.stderr.buffer.write(planner.dumps(p.document()) + b"\n")
        return EXIT_BAD_INPUT
    ext = args.output.lower().rsplit(".", 1)[-1]
    fmt = ext if ext in ("svg", "gif") else "png"
    with open(args.output, "wb") as f:
        f.write(to_picture(doc, fmt))
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    code: int = args.run(args)
    return code


if __name__ == "__main__":
    sys.exit(main())
