"""The HTTP service and command line of stepover (FastAPI; the planner itself lives in ``planner``).

Kept import-light on purpose: the process-pool workers import :mod:`app.worker`, which must not
pull in FastAPI or set up any server state.
"""
