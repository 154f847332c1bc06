"""GET /viewer: one self-contained page that plans a step-over and animates it in the browser.

The page (``app/viewer.html``) is plain HTML, CSS and JavaScript in one file: no CDN, no build
step, nothing fetched but the page itself, ``POST /v1/plan`` and the robot's envelope
(``GET /v1/robots/{name}/envelope``) on the same host, so it works
in a lab without internet. The service fills in what the page cannot know: the built-in robot
names and whether the API needs a key. A Content-Security-Policy with the hashes of the
page's own script and style makes the browser refuse anything else (another host, an injected
script), which also makes "nothing leaves the host" something the browser enforces rather
than a promise.
"""

from __future__ import annotations

import base64
import hashlib
import json
import re
from functools import cache
from importlib.resources import files

from fastapi import APIRouter, Request
from starlette.responses import Response

from app.settings import Settings
from planner.robot.builtin import builtin_robots

PLACEHOLDER = "__STEPOVER_CONFIG__"

_BLOCK = {tag: re.compile(rf"<{tag}>(.*?)</{tag}>", re.S) for tag in ("script", "style")}


@cache
def template() -> str:
    return files("app").joinpath("viewer.html").read_text(encoding="utf-8")


def _sha256(text: str) -> str:
    return "'sha256-" + base64.b64encode(hashlib.sha256(text.encode()).digest()).decode() + "'"


@cache
def content_security_policy() -> str:
    """Only the page's own inline script and style (by hash) run; only this host is called."""
    page = template()
    scripts = " ".join(_sha256(m) for m in _BLOCK["script"].findall(page))
    styles = " ".join(_sha256(m) for m in _BLOCK["style"].findall(page))
    return (
        f"default-src 'none'; script-src {scripts}; style-src {styles}; connect-src 'self'; "
        "img-src 'self' data:; base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
    )


def page(settings: Settings) -> str:
    config = {"robots": sorted(builtin_robots()), "api_key_required": settings.api_key is not None}
    # The config sits in a <script type="application/json"> block (data, never executed);
    # escaping "<" keeps any text in it from closing that block.
    text = json.dumps(config).replace("<", "\\u003c")
    return template().replace(PLACEHOLDER, text, 1)


pages = APIRouter(tags=["viewer"])


@pages.get("/viewer", include_in_schema=False)
async def viewer(request: Request) -> Response:
    settings: Settings = request.app.state.service.settings
    return Response(
        page(settings),
        media_type="text/html; charset=utf-8",
        headers={
            "Content-Security-Policy": content_security_policy(),
            "X-Content-Type-Options": "nosniff",
            "Referrer-Policy": "no-referrer",
            "Cache-Control": "no-cache",
        },
    )
