"""GET /viewer: the page itself (in-process), then what a person sees in a real browser.

The browser tests run Debian's headless Chromium through Selenium against the real service
(``stepover serve`` on a free 127.0.0.1 port, one planner process, an API key), so they cover
the form, the key, the plan request, the animation, the slider, and the refusal and
validation messages as they are drawn. ``.ci/run`` installs Chromium, chromedriver and
Selenium and sets STEPOVER_REQUIRE_BROWSER=1, which turns a missing browser into a failure;
elsewhere the browser tests are skipped with the reason.
"""

from __future__ import annotations

import base64
import copy
import hashlib
import json
import math
import os
import re
import shutil
import tempfile
import time
import warnings
from collections.abc import Iterator
from html.parser import HTMLParser
from typing import Any
from urllib.parse import urlsplit

import httpx
import numpy as np
import pytest

from planner.robot.builtin import builtin_robots

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

from app.localserver import LocalServer
from app.main import create_app
from app.settings import defaults

KEY = "viewer-test-key"
PAPER = {"obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0}}
TALL = {"obstacle": {"height": 0.60, "width": 0.30, "distance": 1.0}}
CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
# Headless as root on a closed network: without the background-networking flags Chromium's
# own connections (updates, sync, field trials) are refused and slow everything down.
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


# The page, in-process -----------------------------------------------------------------
class _Links(HTMLParser):
    """Every URL the markup would make a browser load, and the inline blocks."""

    def __init__(self) -> None:
        super().__init__()
        self.urls: list[tuple[str, str, str]] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append(tag)
        for name, value in attrs:
            if name in ("src", "href", "action", "srcset", "poster", "data") and value:
                self.urls.append((tag, name, value))


BUILTINS = sorted(builtin_robots())  # this install's (Talos with the robots extra)


def _viewer(**settings: Any) -> httpx.Response:
    # No lifespan, so no pool: the page is served without the planner workers (each
    # started pool would warm two workers up, 25 s of both cores, for nothing).
    return TestClient(create_app(defaults(**settings))).get("/viewer")


def _config(html: str) -> dict[str, Any]:
    m = re.search(r'<script id="stepover-config" type="application/json">(.*?)</script>', html)
    assert m is not None
    return dict(json.loads(m.group(1)))


def test_viewer_page_is_one_self_contained_file() -> None:
    r = _viewer()
    assert r.status_code == 200
    assert r.headers["content-type"] == "text/html; charset=utf-8"
    html = r.text
    assert 20_000 < len(r.content) < 150_000
    links = _Links()
    links.feed(html)
    for tag, attr, url in links.urls:
        # Only this host: relative paths (v1/plan, docs) or inline data.
        parts = urlsplit(url)
        assert not parts.scheme or parts.scheme == "data", (tag, attr, url)
        assert not parts.netloc, (tag, attr, url)
    assert {u for _, _, u in links.urls} == {"data:,", "docs"}
    assert "http://" not in html and "https://" not in html
    assert "@import" not in html and "url(" not in html
    assert "fetch(" in html and '"v1/plan"' in html
    assert links.tags.count("script") == 2  # the config (data) and the one inline script
    # the built-ins this install has (Talos with the robots extra)
    assert _config(html) == {"robots": BUILTINS, "api_key_required": False}


def test_viewer_csp_admits_only_its_own_script_and_this_host() -> None:
    r = _viewer()
    directives = r.headers["content-security-policy"].split("; ")
    csp = dict(d.partition(" ")[::2] for d in directives)
    assert csp["default-src"] == "'none'"
    assert csp["connect-src"] == "'self'"
    scripts = re.findall(r"<script>(.*?)</script>", r.text, re.S)
    assert len(scripts) == 1
    digest = base64.b64encode(hashlib.sha256(scripts[0].encode()).digest()).decode()
    assert csp["script-src"] == f"'sha256-{digest}'"
    assert "unsafe" not in r.headers["content-security-policy"]
    assert r.headers["x-content-type-options"] == "nosniff"


def test_viewer_asks_for_the_key_only_when_the_service_has_one() -> None:
    r = _viewer(api_key="secret-123")
    assert r.status_code == 200  # the page is open, like /docs; its API calls need the key
    assert _config(r.text)["api_key_required"] is True
    assert "secret-123" not in r.text


def test_viewer_is_not_an_api_operation() -> None:
    spec = create_app(defaults()).openapi()
    assert "/viewer" not in spec["paths"]


# The browser ----------------------------------------------------------------------------
def _browser_missing() -> str | None:
    for path in (CHROMIUM, CHROMEDRIVER):
        if not os.path.exists(path):
            return f"{path} is missing (apt-get install chromium chromium-driver)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install selenium)"
    return None


@pytest.fixture(scope="module")
def browser_server() -> Iterator[LocalServer]:
    missing = _browser_missing()
    if missing is not None:
        if os.environ.get("STEPOVER_REQUIRE_BROWSER") == "1":
            pytest.fail(f"browser tests required but {missing}")
        pytest.skip(missing)
    env = {"STEPOVER_WORKERS": "1", "STEPOVER_WARM_REFINE": "false", "STEPOVER_API_KEY": KEY}
    with LocalServer(env) as s:
        yield s


def start_chromium(profile: str, width: int = 1400, height: int = 1800) -> Any:
    """Headless Debian Chromium through Debian's chromedriver (never Selenium Manager, which
    would try to download a browser), logging every network request it makes."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in [*CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}"]:
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"performance": "ALL", "browser": "ALL"})
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


@pytest.fixture(scope="module")
def driver(browser_server: LocalServer) -> Iterator[Any]:
    profile = tempfile.mkdtemp(prefix="stepover-chromium-")
    d = start_chromium(profile)
    try:
        yield d
    finally:
        d.quit()
        shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture
def page(driver: Any, browser_server: LocalServer) -> Any:
    """The viewer freshly loaded, with the network log emptied."""
    driver.get(browser_server.url + "/viewer")
    driver.get_log("performance")
    return driver


def _by_id(d: Any, name: str) -> Any:
    from selenium.webdriver.common.by import By

    return d.find_element(By.ID, name)


def _fill(d: Any, values: dict[str, str]) -> None:
    from selenium.webdriver.common.by import By

    for loc, value in values.items():
        box = d.find_element(By.CSS_SELECTOR, f'[data-loc="{loc}"]')
        box.clear()
        box.send_keys(value)


def _submit(d: Any, key: str = KEY, timeout: float = 60.0) -> str:
    """Type the key, press the button, wait for the answer; the page state after it."""
    from selenium.webdriver.support.ui import WebDriverWait

    field = _by_id(d, "f-api-key")
    field.clear()
    field.send_keys(key)
    _by_id(d, "submit").click()
    body = _by_id(d, "f-api-key").parent.find_element("tag name", "body")
    WebDriverWait(d, timeout).until(
        lambda _: body.get_attribute("data-state") not in ("idle", "loading")
    )
    return str(body.get_attribute("data-state"))


def _requested_urls(d: Any) -> list[str]:
    urls = []
    for entry in d.get_log("performance"):
        msg = json.loads(entry["message"])["message"]
        if msg["method"] == "Network.requestWillBeSent":
            urls.append(msg["params"]["request"]["url"])
    return urls


# Centroid and count of the scene's pixels drawn in each leg's colour (the strokes of the
# thigh, shank and foot): what a person sees of the legs, measured on the canvas itself.
_LEG_PIXELS = """
const c = document.getElementById('scene'), g = c.getContext('2d');
const px = g.getImageData(0, 0, c.width, c.height).data, out = {};
for (const [side, rgb] of [['left', [31, 119, 180]], ['right', [217, 96, 12]]]) {
  let n = 0, sx = 0, sy = 0;
  for (let i = 0; i < px.length; i += 4) {
    if (Math.abs(px[i] - rgb[0]) + Math.abs(px[i + 1] - rgb[1]) + Math.abs(px[i + 2] - rgb[2]) < 30
        && px[i + 3] > 200) {
      const p = i / 4; n++; sx += p % c.width; sy += Math.floor(p / c.width);
    }
  }
  out[side] = {n, x: n ? sx / n : null, y: n ? sy / n : null};
}
return out;
"""


def _seek(d: Any, k: int) -> None:
    # As a user dragging the slider: set the value, fire the input event the page listens to.
    d.execute_script(
        "const s = document.getElementById('time'); s.value = String(arguments[0]);"
        "s.dispatchEvent(new Event('input', {bubbles: true}));",
        k,
    )


def test_page_loads_with_no_request_leaving_the_host(
    page: Any, browser_server: LocalServer
) -> None:
    page.get(browser_server.url + "/viewer")
    assert _by_id(page, "f-api-key").is_displayed()  # the service has a key: the form asks
    options = _by_id(page, "f-robot").find_elements("tag name", "option")
    assert [o.text for o in options] == BUILTINS
    assert _submit(page) == "plan"
    host = urlsplit(browser_server.url).netloc
    urls = _requested_urls(page)
    assert any(u.endswith("/viewer") for u in urls) and any("/v1/plan" in u for u in urls)
    for u in urls:
        parts = urlsplit(u)
        assert parts.scheme == "data" or parts.netloc == host, u
    resources = page.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name)"
    )
    assert resources and all(urlsplit(u).netloc == host for u in resources), resources
    # No script error and no Content-Security-Policy violation on the way.
    severe = [e for e in page.get_log("browser") if e["level"] == "SEVERE"]
    assert severe == []


def test_paper_case_draws_the_animation(page: Any) -> None:
    start = time.perf_counter()
    assert _submit(page) == "plan"
    elapsed = time.perf_counter() - start
    legs = page.execute_script(_LEG_PIXELS)
    assert legs["left"]["n"] > 200 and legs["right"]["n"] > 200, legs
    slider = _by_id(page, "time")
    assert int(slider.get_attribute("max")) == 2992  # 14.96 s at 5 ms: one position a sample
    # Every chart is drawn (some ink on each canvas).
    for name in ("balance", "angle-hip", "angle-knee", "speed-ankle"):
        ink = page.execute_script(
            "const c = document.getElementById(arguments[0]), g = c.getContext('2d');"
            "const d = g.getImageData(0, 0, c.width, c.height).data; let n = 0;"
            "for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++; return n;",
            f"chart-{name}",
        )
        assert ink > 2000, name
    diag = _by_id(page, "diagnostics").text
    assert "Clearance: the legs come no closer than 31.0 mm to the obstacle" in diag
    assert "the ZMP stays at least" in diag
    for kind in ("hip", "knee", "ankle"):
        assert f"Peak {kind} speed" in diag
    assert "first leg over the obstacle" in _by_id(page, "footholds").text
    print(f"\nthe paper's case planned and drawn in {elapsed:.2f} s")  # reported, not asserted


def test_the_crossing_swings_are_a_choice_of_the_form(page: Any) -> None:
    """The form's "crossing swings": the default (swings: auto) starts the optimisation
    from the robot's atlas of solved problems (HRP-2's: issue 28), whose low swings stop
    once they meet their rows (soles under 15 cm over the boundary);
    "lowest" (swings: low) lets its cost settle (a few cm); "the paper's chain's" (swings:
    chain) starts from the chain's motion (0.35-0.41 m). The diagnostics say how high the
    soles pass and where the optimisation started."""
    import re

    from selenium.webdriver.support.ui import Select

    def soles(diag: str) -> float:
        m = re.search(r"Swing soles: at most left ([\d.]+) mm, right ([\d.]+) mm above", diag)
        assert m, diag
        return max(float(m[1]), float(m[2]))

    assert _submit(page) == "plan"
    default = _by_id(page, "diagnostics").text
    assert "(the optimisation started from the robot's atlas of solved problems)" in default
    assert 20.0 < soles(default) < 150.0
    Select(_by_id(page, "f-swings")).select_by_value("low")
    assert _submit(page) == "plan"
    low = _by_id(page, "diagnostics").text
    assert "(the optimisation started from low swings)" in low
    assert soles(low) < 50.0
    Select(_by_id(page, "f-swings")).select_by_value("chain")
    assert _submit(page) == "plan"
    chain = _by_id(page, "diagnostics").text
    assert "(the optimisation started from the paper's chain)" in chain
    assert soles(chain) > 300.0
    Select(_by_id(page, "f-swings")).select_by_value("auto")


def _paper_document(server: LocalServer, plane: str = "sagittal") -> dict:
    """The paper's case as the service plans it (no timings: the same bytes every time)."""
    r = httpx.post(
        server.url + "/v1/plan",
        json={**PAPER, "plane": plane},
        params={"timings": "false"},
        headers={"Authorization": f"Bearer {KEY}"},
        timeout=60,
    )
    assert r.status_code == 200
    return r.json()


def _pitch_speed_peaks(doc: dict) -> dict[str, float]:
    """The planner's peak speed of each pitch joint kind over both legs, for the document's
    joints: a plan in 3-D carries the 3-D legs' joints (diagnostics.joint_peaks_3d), a
    sagittal one the sagittal legs' (diagnostics.max_joint_speed)."""
    if doc.get("plane") != "3d":
        return dict(doc["diagnostics"]["max_joint_speed"])
    p3 = doc["diagnostics"]["joint_peaks_3d"]
    return {
        kind: max(p3[f"{side}_{kind}"]["speed"] for side in ("left", "right"))
        for kind in ("hip", "knee", "ankle")
    }


def test_peak_speeds_are_the_planners_and_limits_show_when_the_model_has_them(
    page: Any, browser_server: LocalServer
) -> None:
    """Without trajectory.joint_velocities the page differentiates the joint angles itself:
    its peaks match the planner's own (diagnostics.max_joint_speed, in 3-D joint_peaks_3d:
    the document's joints are the 3-D legs'). A plan document with
    joint velocities and robot.speed_limits (HRP-2's) is shown with those instead; a model
    whose speed_limits is null (a custom robot's) gets no limit."""
    assert _submit(page) == "plan"
    served = _by_id(page, "diagnostics").text
    doc = _paper_document(browser_server)
    # As served: with the model's limits when it has them (HRP-2 gains them on main).
    model_limits = doc["robot"].get("speed_limits") or {}
    for kind in ("hip", "knee", "ankle"):
        if model_limits.get(kind) is not None:
            assert f"of the {model_limits[kind]:.2f} rad/s limit" in served
        else:
            assert f"Peak {kind} speed" in served and "gives no speed limit" in served

    show = "window.stepoverViewer.show(arguments[0])"
    bare = copy.deepcopy(doc)
    bare["trajectory"].pop("joint_velocities", None)
    bare["robot"]["speed_limits"] = None
    page.execute_script(show, bare)
    diag = _by_id(page, "diagnostics").text
    peaks = _pitch_speed_peaks(doc)
    for kind, peak in peaks.items():
        assert f"Peak {kind} speed {peak:.2f} rad/s" in diag
    assert diag.count("the robot model gives no speed limit") == 3
    assert "central differences of the joint angles" in diag
    assert "no speed limit in the robot model" in _by_id(page, "readout-speed-hip").text

    limits = {"hip": 4.42233, "knee": 3.9801, "ankle": 5.07937}
    doc["robot"]["speed_limits"] = limits
    dt = doc["trajectory"]["t"][1] - doc["trajectory"]["t"][0]
    # Half the true speeds: proof that the page shows the document's velocities.
    doc["trajectory"]["joint_velocities"] = {
        name: (0.5 * np.gradient(np.asarray(q), dt)).tolist()
        for name, q in doc["trajectory"]["joints"].items()
    }
    page.execute_script(show, doc)
    diag = _by_id(page, "diagnostics").text
    for kind, peak in peaks.items():
        half = max(
            abs(v)
            for s in ("left", "right")
            for v in doc["trajectory"]["joint_velocities"][f"{s}_{kind}"]
        )
        assert half == pytest.approx(peak / 2, abs=1e-3)
        pct = round(100 * half / limits[kind])
        assert f"Peak {kind} speed {half:.2f} rad/s" in diag
        assert f"{pct} % of the {limits[kind]:.2f} rad/s limit" in diag
    assert "the plan's joint velocities" in diag
    assert "no speed limit" not in _by_id(page, "readout-speed-hip").text


def test_a_crossing_at_the_planners_timing_is_said(page: Any, browser_server: LocalServer) -> None:
    """A plan whose crossing steps are at the planner's faster timing (step_over.over_single
    1.2 s where the request's is 2.0: Talos 0.20 x 0.20 m, tests/test_urdf_plans.py) says so
    in the diagnostics; a plan at the request's timing does not."""
    doc = _paper_document(browser_server)
    show = "window.stepoverViewer.show(arguments[0])"
    page.execute_script(show, doc)
    assert "crossing steps take" not in _by_id(page, "diagnostics").text
    doc["step_over"]["over_single"] = 1.2
    page.execute_script(show, doc)
    diag = _by_id(page, "diagnostics").text
    assert "The crossing steps take 1.2 s of single support instead of the request's 2.0 s" in diag


def test_slider_moves_the_legs(page: Any) -> None:
    from selenium.webdriver.common.keys import Keys

    assert _submit(page) == "plan"
    slider = _by_id(page, "time")
    slider.send_keys(Keys.HOME)  # the keyboard, as a person would
    assert slider.get_attribute("value") == "0"
    assert _by_id(page, "clock").text.startswith("0.00 s")
    # 7.0 s: the first (right) leg swings over while the left stands; 9.5 s: the right leg
    # stands beyond the obstacle while the left swings over.
    _seek(page, 1400)
    first = page.execute_script(_LEG_PIXELS)
    assert _by_id(page, "clock").text.startswith("7.00 s")
    _seek(page, 1900)
    second = page.execute_script(_LEG_PIXELS)
    assert _by_id(page, "clock").text.startswith("9.50 s")
    for side in ("left", "right"):
        a, b = first[side], second[side]
        assert a["n"] > 100 and b["n"] > 100, (side, a, b)
        # The drawn leg itself moved (by tens of pixels; the scale is about 350 px/m), not
        # just a label redrawn.
        assert math.hypot(b["x"] - a["x"], b["y"] - a["y"]) > 40, (side, a, b)


def test_play_advances_the_time(page: Any) -> None:
    assert _submit(page) == "plan"
    _seek(page, 1000)
    t0 = time.perf_counter()
    _by_id(page, "play").click()
    time.sleep(1.0)
    _by_id(page, "play").click()  # pause
    elapsed = time.perf_counter() - t0  # 1 s plus the clicks' latency (more on a busy machine)
    k = int(_by_id(page, "time").get_attribute("value"))
    # real time: 200 samples a second, within the elapsed time of the two clicks
    assert 1000 + 100 <= k <= 1000 + 200 * elapsed + 100, (k, elapsed)
    assert "Play" in _by_id(page, "play").text


def test_the_plans_pictures_download_from_the_page(page: Any) -> None:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    assert _submit(page) == "plan"
    for fmt, media in (("gif", "image/gif"), ("csv", "text/csv")):
        page.find_element(By.CSS_SELECTOR, f'[data-download="{fmt}"]').click()
        got = WebDriverWait(page, 60).until(
            lambda d, fmt=fmt: d.execute_script(
                "const x = window.stepoverViewer.lastDownload; "
                "return x && x.format === arguments[0] ? x : null",
                fmt,
            )
        )
        assert got["type"].startswith(media) and got["size"] > 50_000, got
        assert f"stepover-plan.{fmt}" in _by_id(page, "download-status").text


def test_infeasible_obstacle_shows_the_reason(page: Any, browser_server: LocalServer) -> None:
    _fill(page, {"obstacle.height": "0.60", "obstacle.width": "0.30"})
    assert _submit(page) == "refused"
    r = httpx.post(
        browser_server.url + "/v1/plan",
        json=TALL,
        headers={"Authorization": f"Bearer {KEY}"},
        timeout=60,
    )
    assert r.status_code == 422
    reason = r.json()["reason"]
    box = _by_id(page, "problem")
    assert box.is_displayed()
    assert "This obstacle cannot be stepped over" in box.text
    assert _by_id(page, "refusal-reason").text == reason


def test_bad_fields_show_the_services_messages(page: Any) -> None:
    from selenium.webdriver.common.by import By

    _fill(page, {"obstacle.height": "-0.1", "safety_margin.vertical": "lots"})
    assert _submit(page) == "invalid"

    def message(loc: str) -> str:
        return str(page.find_element(By.CSS_SELECTOR, f'.field-error[data-for="{loc}"]').text)

    assert message("obstacle.height") == "Input should be greater than 0"
    assert message("safety_margin.vertical") == "Input should be a valid number"
    assert message("obstacle.width") == ""
    height = page.find_element(By.CSS_SELECTOR, '[data-loc="obstacle.height"]')
    assert height.get_attribute("aria-invalid") == "true"
    assert "Please correct the marked fields" in _by_id(page, "problem").text
    # Corrected, the same form plans and the messages go.
    _fill(page, {"obstacle.height": "0.20", "safety_margin.vertical": "0.03"})
    assert _submit(page) == "plan"
    assert message("obstacle.height") == ""
    assert not _by_id(page, "problem").is_displayed()


def test_wrong_api_key_is_said_plainly(page: Any) -> None:
    assert _submit(page, key="not-the-key") == "error"
    assert "API key needed" in _by_id(page, "problem").text
    assert (
        "this key was refused"
        in _by_id(page, "f-api-key").find_element("xpath", "following-sibling::span").text
    )


# The front and top views (a plan in 3-D) ----------------------------------------------------
# Pixels of the lateral canvases at device coordinates; the page's own projections of a
# point (front: y, z; top: x, y) to those coordinates; and what it drew at the sample.
_LATERAL = """
const L = window.stepoverViewer.lateral;
if (!L) return null;
const rgba = (id, p) => Array.from(document.getElementById(id).getContext('2d')
  .getImageData(Math.round(p[0]), Math.round(p[1]), 1, 1).data);
const out = {drawn: L.drawn, pixels: {}};
for (const [name, id, view, a, b, dx, dy] of arguments[0]) {
  const p = L[view].px(a, b);
  out.pixels[name] = {at: [p[0] + dx, p[1] + dy], rgba: rgba(id, [p[0] + dx, p[1] + dy])};
}
out.scale = {front: L.front.scale, top: L.top.scale};
out.axes = {front: [L.front.px(0, 0), L.front.px(0.1, 0), L.front.px(0, 0.1)],
            top: [L.top.px(0, 0), L.top.px(0.1, 0), L.top.px(0, 0.1)]};
return out;
"""
RGB = {
    "left": (31, 119, 180),
    "right": (217, 96, 12),
    "trunk": (89, 97, 107),
    "zmp": (27, 95, 168),
    "background": (251, 252, 253),
}


def _is(rgba: list[int], colour: str, tol: int = 40) -> bool:
    r, g, b = RGB[colour]
    return rgba[3] == 255 and abs(rgba[0] - r) + abs(rgba[1] - g) + abs(rgba[2] - b) < tol


def _greenish(rgba: list[int]) -> bool:
    """The support polygon's translucent green over the canvas."""
    return rgba[1] - rgba[0] > 25 and rgba[1] - rgba[2] > 10


def _lateral_pixels(d: Any, doc: dict, k: int) -> dict[str, Any]:
    """At sample k: where the page puts the document's numbers and what colour is there."""
    tr, robot = doc["trajectory"], doc["robot"]
    foot, half = robot["foot"], robot["hip_width"] / 2
    inner, outer = foot["inner"], foot["outer"]
    hy, hz = tr["hip"]["y"][k], tr["hip"]["z"][k]
    yl = tr["left"]["ankle"]["y"][k]
    xl = tr["left"]["ankle"]["x"][k]
    yr = tr["right"]["ankle"]["y"][k]
    zr = max(0.0, tr["right"]["ankle"]["z"][k] - robot["ankle_height"])

    def shank_mid(side: str) -> tuple[float, float]:
        leg = tr[side]
        return (
            (leg["knee"]["y"][k] + leg["ankle"]["y"][k]) / 2,
            (leg["knee"]["z"][k] + leg["ankle"]["z"][k]) / 2,
        )

    probes = [
        # front view: the left (standing) sole's plate from inner to outer edge, at z = 0
        ("left sole inner", "front", "front", yl - inner + 0.008, 0.0, 0, -2),
        ("left sole outer", "front", "front", yl + outer - 0.008, 0.0, 0, -2),
        ("past left inner", "front", "front", yl - inner, 0.0, -5, -2),
        ("past left outer", "front", "front", yl + outer, 0.0, 5, -2),
        # the right sole in the air, at its height
        ("right sole", "front", "front", yr - outer + 0.008, zr, 0, -2),
        ("left shank", "front", "front", *shank_mid("left"), 0, 0),
        ("right shank", "front", "front", *shank_mid("right"), 0, 0),
        ("pelvis", "front", "front", hy - half / 2, hz, 0, 0),
        # the ZMP's y: the dot 18 px under the floor
        ("front zmp", "front", "front", tr["zmp_y"][k], 0.0, 0, 18),
        # top view: the ZMP now, and the support polygon (the left sole) by its corners
        ("top zmp", "top", "top", tr["zmp"][k], tr["zmp_y"][k], 0, 0),
    ]
    x0, x1 = xl - foot["heel"], xl + foot["toe"]
    for name, x, y, sx, sy in (
        ("heel inner", x0, yl - inner, 1, 1),
        ("toe inner", x1, yl - inner, -1, 1),
        ("toe outer", x1, yl + outer, -1, -1),
        ("heel outer", x0, yl + outer, 1, -1),
    ):
        # +x is right on the canvas, +y up: "inside" is (sx, -sy) pixels away
        probes.append((f"in {name}", "top", "top", x, y, 4 * sx, -4 * sy))
        probes.append((f"out {name}", "top", "top", x, y, -4 * sx, 4 * sy))
    got: dict[str, Any] = d.execute_script(_LATERAL, probes)
    return got


def test_a_3d_plan_draws_the_front_and_top_views(page: Any, browser_server: LocalServer) -> None:
    """The paper's case in 3-D (the form's default): the front view (y–z) and the top view
    (x–y) are drawn and follow the slider; the soles, the legs, the pelvis and the ZMP are
    where the document's numbers put them, in the page's own projection of each view."""
    from selenium.webdriver.support.ui import Select

    Select(_by_id(page, "f-plane")).select_by_value("3d")
    assert _submit(page) == "plan"
    for name in ("front", "top", "chart-balance-y"):
        canvas = _by_id(page, name)
        assert canvas.is_displayed(), name
        assert canvas.size["width"] > 150 and canvas.size["height"] > 150, (name, canvas.size)
    assert not _by_id(page, "lateral-note").is_displayed()
    doc = _paper_document(browser_server, "3d")
    assert doc["plane"] == "3d"
    page.execute_script("window.stepoverViewer.show(arguments[0])", doc)
    tr, robot = doc["trajectory"], doc["robot"]
    foot = robot["foot"]

    k = 1400  # 7.0 s: the right leg swings over the obstacle, the left sole stands
    assert tr["left"]["support"][k] and not tr["right"]["support"][k]
    _seek(page, k)
    got = _lateral_pixels(page, doc, k)
    px = {name: p["rgba"] for name, p in got["pixels"].items()}
    # The projections: +y to the right in the front view (seen from ahead), z up; +x to
    # the right and +y up in the top view, at one scale in both directions.
    (o, ey, ez), (to, tx, ty) = got["axes"]["front"], got["axes"]["top"]
    assert ey[0] > o[0] and ey[1] == o[1] and ez[1] < o[1] and ez[0] == o[0]
    assert tx[0] > to[0] and ty[1] < to[1]
    assert tx[0] - to[0] == pytest.approx(to[1] - ty[1])
    # Front view: the standing left sole spans exactly y_left - inner ... y_left + outer.
    assert _is(px["left sole inner"], "left") and _is(px["left sole outer"], "left"), px
    assert not _is(px["past left inner"], "left") and not _is(px["past left outer"], "left"), px
    assert _is(px["right sole"], "right"), px
    assert _is(px["left shank"], "left") and _is(px["right shank"], "right"), px
    assert _is(px["pelvis"], "trunk"), px
    assert _is(px["front zmp"], "zmp") and _is(px["top zmp"], "zmp"), px
    drawn = got["drawn"]
    yl = tr["left"]["ankle"]["y"][k]
    assert yl == pytest.approx(robot["step_width"] / 2)
    assert drawn["front"]["soles"]["left"] == pytest.approx(
        {"lo": yl - foot["inner"], "hi": yl + foot["outer"], "z": 0.0}
    )
    hy, half = tr["hip"]["y"][k], robot["hip_width"] / 2
    assert drawn["front"]["hips"]["left"] == pytest.approx([hy + half, tr["hip"]["z"][k]])
    assert drawn["front"]["hips"]["right"] == pytest.approx([hy - half, tr["hip"]["z"][k]])
    assert drawn["front"]["zmp_y"] == tr["zmp_y"][k]
    assert drawn["front"]["cog"] == [tr["cog"]["y"][k], tr["cog"]["z"][k]]
    # Top view: the support polygon in single support is the left sole's rectangle.
    xl = tr["left"]["ankle"]["x"][k]
    rect = {
        (round(x, 9), round(y, 9))
        for x in (xl - foot["heel"], xl + foot["toe"])
        for y in (yl - foot["inner"], yl + foot["outer"])
    }
    assert {(round(x, 9), round(y, 9)) for x, y in drawn["top"]["support"]} == rect
    for corner in ("heel inner", "toe inner", "toe outer", "heel outer"):
        assert _greenish(px[f"in {corner}"]), (corner, px[f"in {corner}"])
        assert not _greenish(px[f"out {corner}"]), (corner, px[f"out {corner}"])
    assert drawn["top"]["zmp"] == [tr["zmp"][k], tr["zmp_y"][k]]
    assert drawn["top"]["zmp_ref"] == [tr["zmp_ref"][k], tr["zmp_ref_y"][k]]

    # Both views follow the slider: 9.5 s, the left leg swings while the right stands.
    k2 = 1900
    _seek(page, k2)
    later = page.execute_script(
        _LATERAL, [("top zmp", "top", "top", tr["zmp"][k2], tr["zmp_y"][k2], 0, 0)]
    )
    assert later["drawn"]["top"]["zmp"] == [tr["zmp"][k2], tr["zmp_y"][k2]]
    assert _is(later["pixels"]["top zmp"]["rgba"], "zmp")
    moved = later["pixels"]["top zmp"]["at"][0] - got["pixels"]["top zmp"]["at"][0]
    assert moved > 100, moved  # the ZMP moved on by ~0.6 m in x
    xr, yr = tr["right"]["ankle"]["x"][k2], tr["right"]["ankle"]["y"][k2]
    assert tr["right"]["support"][k2] and not tr["left"]["support"][k2]
    assert {(round(x, 9), round(y, 9)) for x, y in later["drawn"]["top"]["support"]} == {
        (round(x, 9), round(y, 9))
        for x in (xr - foot["heel"], xr + foot["toe"])
        for y in (yr - foot["outer"], yr + foot["inner"])
    }
    assert later["drawn"]["front"]["soles"]["left"]["z"] > 0.05  # the left sole in the air
    # The lateral balance chart and the footholds' y.
    readout = _by_id(page, "readout-balance-y").text
    assert f"ZMP y {tr['zmp_y'][k2]:.3f} m" in readout
    assert "y (m)" in _by_id(page, "footholds").text
    diag = _by_id(page, "diagnostics").text
    assert (
        "inside the support polygon (x and y)" in diag and "Lateral motion: the CoG sways" in diag
    )
    Select(_by_id(page, "f-plane")).select_by_value("3d")  # the form as it was


def test_a_sagittal_plan_has_a_note_and_no_front_view(
    page: Any, browser_server: LocalServer
) -> None:
    """Asked for in the sagittal plane alone, the plan has no lateral motion: the page says
    so and draws neither the front nor the top view (nor the lateral chart); the sagittal
    view is as before. An old document without plane or y is shown the same way."""
    from selenium.webdriver.support.ui import Select

    page.get_log("browser")  # the earlier tests' messages (this driver serves the module)
    Select(_by_id(page, "f-plane")).select_by_value("sagittal")
    assert _submit(page) == "plan"
    note = _by_id(page, "lateral-note")
    assert note.is_displayed()
    assert "sagittal plan" in note.text and "no lateral motion" in note.text
    for name in ("front", "top", "chart-balance-y"):
        assert not _by_id(page, name).is_displayed(), name
    assert page.execute_script("return window.stepoverViewer.lateral") is None
    assert page.execute_script("return window.stepoverViewer.plan.plane") == "sagittal"
    legs = page.execute_script(_LEG_PIXELS)
    assert legs["left"]["n"] > 200 and legs["right"]["n"] > 200, legs
    assert "y (m)" not in _by_id(page, "footholds").text
    assert "Sagittal plan (plane: sagittal): no lateral motion" in _by_id(page, "diagnostics").text

    old = _paper_document(browser_server, "3d")
    old.pop("plane")
    tr = old["trajectory"]
    for key in ("zmp_ref_y", "zmp_first_loop_y", "zmp_y"):
        tr.pop(key)
    for point in (
        tr["hip"],
        tr["cog"],
        *(tr[s][p] for s in ("left", "right") for p in ("knee", "ankle")),
    ):
        point.pop("y")
    page.execute_script("window.stepoverViewer.show(arguments[0])", old)
    assert "no lateral motion (no y in it)" in _by_id(page, "lateral-note").text
    assert not _by_id(page, "front").is_displayed()
    assert [e for e in page.get_log("browser") if e["level"] == "SEVERE"] == []


# The envelope: what the robot steps over (GET /v1/robots/{name}/envelope) ----------------
def _envelope_doc(server: LocalServer, robot: str = "hrp2", **margins: float) -> httpx.Response:
    return httpx.get(
        f"{server.url}/v1/robots/{robot}/envelope",
        params=margins,
        headers={"Authorization": f"Bearer {KEY}"},
        timeout=30,
    )


def _envelope_state(d: Any, timeout: float = 30.0) -> str:
    """The envelope panel's state once its answer is in: shown or error."""
    from selenium.webdriver.support.ui import WebDriverWait

    panel = _by_id(d, "envelope-panel")
    WebDriverWait(d, timeout).until(
        lambda _: panel.get_attribute("data-state") in ("shown", "error")
    )
    return str(panel.get_attribute("data-state"))


def _open_envelope(d: Any, key: str = KEY) -> str:
    """Type the key and press "What can it step over?"; the panel's state after the answer."""
    field = _by_id(d, "f-api-key")
    field.clear()
    field.send_keys(key)
    _by_id(d, "envelope-button").click()
    return _envelope_state(d)


_DRAWN_CELLS = """
return Array.from(document.querySelectorAll('#envelope-plot g.cell')).map(g => ({
  width: Number(g.dataset.width), height: Number(g.dataset.height), status: g.dataset.status,
  limit: g.dataset.limit || null, title: g.querySelector('title').textContent}));
"""


def test_the_envelope_draws_every_cell_of_hrp2s_atlas(
    page: Any, browser_server: LocalServer
) -> None:
    """For the form's robot and margins the page asks the service for the envelope (with the
    key, nothing from another host) and draws one marker per cell of the JSON, by status and
    (refused) by limit, the largest executable height per width as a line, and says the
    largest height for the form's width: at an atlas width, and between two of them."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    r = _envelope_doc(browser_server, horizontal=0.02, vertical=0.04)
    assert r.status_code == 200, r.text
    doc = r.json()
    cols = sorted(doc["widths"], key=lambda c: c["width"])

    def refused_below(col: dict) -> list[dict]:
        return [
            c
            for c in doc["cells"]
            if c["status"] == "refused"
            and c["width"] == col["width"]
            and col["max_height"] is not None
            and c["height"] < col["max_height"]
        ]

    # a width with a limit above its largest height; one with refusals below it, if any
    tops = [c for c in cols if c["max_height"] is not None and c["limit_above"]]
    col = next((c for c in tops if refused_below(c)), tops[0])
    Select(_by_id(page, "f-robot")).select_by_value("hrp2")
    _fill(
        page,
        {
            "safety_margin.horizontal": "0.02",
            "safety_margin.vertical": "0.04",
            "obstacle.width": f"{col['width']:g}",
        },
    )
    assert _open_envelope(page) == "shown"
    assert _by_id(page, "envelope-title").text == "What hrp2 steps over"

    drawn = page.execute_script(_DRAWN_CELLS)
    assert len(drawn) == len(doc["cells"]) > 50
    key = ("width", "height", "status")
    assert sorted(tuple(c[k] for k in key) for c in drawn) == sorted(
        tuple(c[k] for k in key) for c in doc["cells"]
    )
    refused = [c for c in drawn if c["status"] == "refused"]
    assert refused and all(f"limit: {c['limit']}" in c["title"] for c in refused)
    limits = {c["limit"] for c in doc["cells"] if c["status"] == "refused"}
    assert {c["limit"] for c in refused} == limits
    legend = _by_id(page, "envelope-legend").text
    for name in limits:
        assert f"refused: {name}" in legend
    assert "executable by the chain alone" in legend and "after the second stage" in legend
    line = page.execute_script("return window.stepoverViewer.envelope.drawn.line")
    assert line == [[c["width"], c["max_height"]] for c in cols if c["max_height"] is not None]

    summary = _by_id(page, "envelope-summary").text
    expected = (
        f"For the form's width, {col['width']:g} m: hrp2 steps over obstacles up to "
        f"{col['max_height']:g} m high; the limit above it is {col['limit_above']}."
    )
    lower = refused_below(col)
    if lower:  # the atlas's answers need not be monotone in height: the text says so
        heights = ", ".join(f"{c['height']:g} m" for c in lower)
        names = ", ".join(dict.fromkeys(c["limit"] for c in lower))
        expected += f" But it refuses {heights} below it ({names})."
    assert summary == expected
    # Hovering a refused cell names its limit under the plot.
    cell = page.find_element(By.CSS_SELECTOR, "#envelope-plot g.cell.refused")
    ActionChains(page).move_to_element(cell).perform()
    assert f"limit: {cell.get_attribute('data-limit')}" in _by_id(page, "envelope-readout").text

    # Another width in the form: the text follows at once (no new request), here between
    # two of the atlas's widths, naming both.
    urls = _requested_urls(page)
    a, b = cols[0], cols[1]
    _fill(page, {"obstacle.width": f"{(a['width'] + b['width']) / 2:g}"})
    summary = _by_id(page, "envelope-summary").text
    assert "lies between two of the atlas's" in summary
    for c in (a, b):
        assert f"at {c['width']:g} m wide" in summary
        assert f"up to {c['max_height']:g} m high" in summary
    assert not any("/envelope" in u for u in _requested_urls(page))

    # The request: this robot, the form's margins, on this host; no error on the way.
    asked = [u for u in urls if "/envelope" in u]
    assert len(asked) == 1 and asked[0].endswith(
        "/v1/robots/hrp2/envelope?horizontal=0.02&vertical=0.04"
    ), asked
    host = urlsplit(browser_server.url).netloc
    for u in urls:
        parts = urlsplit(u)
        assert parts.scheme == "data" or parts.netloc == host, u
    assert [e for e in page.get_log("browser") if e["level"] == "SEVERE"] == []
    _fill(page, {"safety_margin.horizontal": "0.03", "safety_margin.vertical": "0.03"})
    _fill(page, {"obstacle.width": "0.05"})  # the form as it was


def test_the_envelope_says_plainly_when_there_is_none(
    page: Any, browser_server: LocalServer
) -> None:
    """No atlas (a robot name this install has not: through the page's own fetch, as the
    form's selector only offers the built-ins) shows the service's problem detail in the
    panel, and no drawing; the form's other robot shows whatever the service says of it; a
    wrong key asks for the key."""
    from selenium.webdriver.support.ui import Select

    field = _by_id(page, "f-api-key")
    field.clear()
    field.send_keys(KEY)
    page.execute_script("return window.stepoverViewer.envelopeFor('no-such-robot')")
    assert _envelope_state(page) == "error"
    r = _envelope_doc(browser_server, "no-such-robot")
    assert r.status_code == 404
    problem = _by_id(page, "envelope-problem")
    assert problem.is_displayed()
    assert r.json()["title"] in problem.text
    assert (
        page.find_element("css selector", "#envelope-problem .envelope-detail").text
        == (r.json()["detail"])
    )
    assert not _by_id(page, "envelope-view").is_displayed()
    assert page.execute_script("return window.stepoverViewer.envelope.error.status") == 404

    # The form's other built-in (Talos, when this install has it): drawn if it has an
    # atlas, else its 404 said (the panel open follows the selector).
    if "talos" in BUILTINS:
        Select(_by_id(page, "f-robot")).select_by_value("talos")
        state = _envelope_state(page)
        r = _envelope_doc(browser_server, "talos")
        if r.status_code == 404:
            assert state == "error"
            assert r.json()["detail"] in _by_id(page, "envelope-problem").text
        else:
            assert state == "shown"
            assert len(page.execute_script(_DRAWN_CELLS)) == len(r.json()["cells"])
        Select(_by_id(page, "f-robot")).select_by_value("hrp2")
        assert _envelope_state(page) == "shown"  # and back to HRP-2's

    assert _open_envelope(page, key="not-the-key") == "error"
    assert "API key needed" in _by_id(page, "envelope-problem").text
    host = urlsplit(browser_server.url).netloc
    urls = _requested_urls(page)
    assert any("/v1/robots/no-such-robot/envelope" in u for u in urls)
    assert all(urlsplit(u).scheme == "data" or urlsplit(u).netloc == host for u in urls), urls
