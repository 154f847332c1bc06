"""The ``stepover`` command: run the service, or plan from the shell.

    stepover serve [--host H] [--port P] [--workers N]
    stepover plan REQUEST.json|- [--format json|csv] [--no-timings]
    stepover feasibility REQUEST.json|-
    stepover plot REQUEST.json|- -o plan.png|plan.svg|plan.gif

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


def _compute(args: argparse.Namespace, kind: str) -> int:
    from app.inputs import parse_plan_request
    from app.worker import Format, Options, Outcome, compute
    from planner.errors import Problem

    try:
        body = _read(args.request, sys.stdin.buffer)
    except OSError as exc:
        print(f"stepover: cannot read {args.request}: {exc.strerror}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        req = parse_plan_request(body)
    except Problem as p:
        out = Outcome.of_problem(p)
    else:
        fmt: Format = "csv" if getattr(args, "format", "json") == "csv" else "json"
        timings = not getattr(args, "no_timings", False)
        out = compute("plan" if kind == "plan" else "feasibility", req, Options(fmt, timings))
    stream = sys.stdout.buffer if out.status == 200 else sys.stderr.buffer
    stream.write(out.body if out.body.endswith(b"\n") else out.body + b"\n")
    stream.flush()
    if out.status == 200:
        return EXIT_OK
    return EXIT_BAD_INPUT if out.status < 500 else EXIT_SERVER_FAULT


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
    plan.set_defaults(run=lambda a: _compute(a, "plan"))

    feas = sub.add_parser("feasibility", help="print whether the obstacle can be stepped over")
    feas.add_argument("request", help="request JSON file, or - for stdin")
    feas.set_defaults(run=lambda a: _compute(a, "feasibility"))

    plot = sub.add_parser(
        "plot", help="draw a plan: legs over the obstacle, ZMP and CoG; or animate it (.gif)"
    )
    plot.add_argument("request", help="request JSON file, or - for stdin")
    plot.add_argument(
        "-o", "--output", required=True, help="picture file (.png, .svg, or .gif: animated)"
    )
    plot.set_defaults(run=_plot)
    return p


def _plot(args: argparse.Namespace) -> int:
    import planner
    from app.render import to_picture
    from planner.errors import Problem

    try:
        body = _read(args.request, sys.stdin.buffer)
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
