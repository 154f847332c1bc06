"""The application factory: ``create_app(settings)`` builds one self-contained service.

Everything an app needs (its pool, metrics registry, settings) hangs off ``app.state``;
nothing lives in module globals, so tests can build apps with different settings side by
side. ``app_from_env`` is the factory uvicorn's ``--factory`` flag can call.
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware
from fastapi.middleware.gzip import GZipMiddleware
from fastapi_offline import FastAPIOffline

from app import errors
from app.envelopes import envelopes
from app.metrics import MetricsMiddleware
from app.middleware import BodyLimitMiddleware, DocsPolicyMiddleware
from app.openapi import DESCRIPTION, build_openapi
from app.pool import ExecutorFactory
from app.routes import ops, v1
from app.service import Service
from app.settings import Settings
from app.viewer import pages

log = logging.getLogger("stepover.app")

VERSION = "1.0.0"


# /docs and /redoc load Swagger UI's and ReDoc's scripts, styles and icon from the service
# itself (fastapi-offline ships them), never from a CDN: labs run this without internet.
DOCS_STATIC_URL = "/static-offline-docs"


def create_app(
    settings: Settings | None = None, *, executor_factory: ExecutorFactory | None = None
) -> FastAPI:
    """A new app. ``executor_factory`` swaps the process pool (tests use threads)."""
    settings = settings or Settings()
    service = Service(settings, executor_factory)

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        service.pool.start()  # workers warm up in the background; /readyz tells when done
        log.info(
            "stepover ready for traffic once %d workers are warm (capacity %d)",
            settings.workers,
            settings.capacity,
        )
        try:
            yield
        finally:
            service.pool.shutdown()

    app = FastAPIOffline(
        static_url=DOCS_STATIC_URL,
        # A plan is ~1.5 MB of JSON: highlighting it froze "Try it out" for minutes.
        swagger_ui_parameters={"syntaxHighlight": False},
        title="stepover",
        version=VERSION,
        description=DESCRIPTION,
        lifespan=lifespan,
        openapi_tags=[
            {"name": "planning", "description": "plans, feasibility, robot models"},
            {"name": "envelope", "description": "what a robot steps over, from its atlas"},
            {"name": "operations", "description": "health, readiness, metrics"},
        ],
    )

    def openapi() -> dict[str, Any]:
        if not app.openapi_schema:
            app.openapi_schema = build_openapi(app, settings)
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]  # FastAPI's documented way
    app.state.service = service
    errors.install(app)
    app.include_router(v1)
    app.include_router(envelopes)
    app.include_router(ops)
    app.include_router(pages)
    # add_middleware prepends: the last added is the outermost. Metrics outermost, so they
    # see every answer, the body limit's 413s and CORS preflights included.
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST"],
            allow_headers=["Authorization", "Content-Type"],
            expose_headers=["Retry-After", "Server-Timing"],
        )
    app.add_middleware(BodyLimitMiddleware, limit=settings.max_body_bytes)
    app.add_middleware(DocsPolicyMiddleware, paths=("/docs", "/redoc"))
    # gzip when the client accepts it: a plan document is ~1.5 MB of JSON, ~4x less gzipped.
    # Inside the metrics (they time the compression too); level 6, zlib's default, is ~3x
    # faster than 9 for a few per cent more bytes.
    app.add_middleware(GZipMiddleware, minimum_size=1024, compresslevel=6)
    app.add_middleware(MetricsMiddleware, metrics=service.metrics)
    return app


def app_from_env() -> FastAPI:
    """For ``uvicorn --factory app.main:app_from_env``: settings from STEPOVER_* variables."""
    return create_app(Settings())
