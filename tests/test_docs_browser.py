"""The OpenAPI docs in a real browser (headless Chromium, Selenium), with nothing from the
internet (issue 11: Swagger UI and ReDoc came from a CDN, so /docs and /redoc were blank
pages in a lab without internet).

A real server (uvicorn, process pool, the real planner):
- /docs: every operation of the spec is listed; every resource the page loaded came from
  the service itself; "Try it out" -> "Execute" on POST /v1/plan with its first example
  (the paper's case) shows 200 and a plan document;
- /redoc: renders the title and every operation, from the service only.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any
from urllib.parse import urlsplit

import httpx
import pytest
from browser import console_errors, resource_urls
from selenium.webdriver.common.by import By
from selenium.webdriver.support import expected_conditions as ec
from selenium.webdriver.support.ui import WebDriverWait

from app.localserver import LocalServer


@pytest.fixture(scope="module")
def server() -> Iterator[LocalServer]:
    with LocalServer({"STEPOVER_WORKERS": "1", "STEPOVER_WARM_REFINE": "false"}) as s:
        yield s


@pytest.fixture(scope="module")
def spec(server: LocalServer) -> dict[str, Any]:
    doc: dict[str, Any] = httpx.get(f"{server.url}/openapi.json").json()
    return doc


def operations(spec: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(METHOD, path, summary) of every documented operation."""
    return [
        (method.upper(), path, op.get("summary", ""))
        for path, item in spec["paths"].items()
        for method, op in item.items()
    ]


def assert_only_from(server: LocalServer, browser: Any) -> None:
    """Everything the page fetched came from the service; whatever it asked of another host
    was refused by the docs pages' Content-Security-Policy (ReDoc links its logo from a CDN)."""
    urls = resource_urls(browser)
    here = urlsplit(server.url).netloc
    foreign = [
        u for u in urls if urlsplit(u).scheme in ("http", "https") and urlsplit(u).netloc != here
    ]
    assert not foreign, f"loaded from another host: {foreign}"
    assert not [u for u in urls if urlsplit(u).scheme not in ("http", "https", "data", "blob")]
    errors = console_errors(browser)
    for u in resource_urls(browser, blocked=True):
        assert any(u in e and "Content Security Policy" in e for e in errors), (u, errors)


def test_swagger_ui_lists_every_operation_from_the_service_only(
    browser: Any, server: LocalServer, spec: dict[str, Any]
) -> None:
    browser.get(f"{server.url}/docs")
    wait = WebDriverWait(browser, 60)
    wait.until(ec.presence_of_element_located((By.CSS_SELECTOR, ".opblock")))
    shown = {
        (
            b.find_element(By.CSS_SELECTOR, ".opblock-summary-method").text.strip(),
            b.find_element(By.CSS_SELECTOR, ".opblock-summary-path").get_attribute("data-path"),
        )
        for b in browser.find_elements(By.CSS_SELECTOR, ".opblock")
    }
    want = {(m, p) for m, p, _ in operations(spec)}
    assert shown == want
    assert len(want) >= 8
    assert "stepover" in browser.find_element(By.CSS_SELECTOR, ".info .title").text
    assert any(u.endswith("/swagger-ui-bundle.js") for u in resource_urls(browser))
    assert_only_from(server, browser)
    assert not console_errors(browser)


def test_swagger_ui_try_it_out_plans_the_papers_case(browser: Any, server: LocalServer) -> None:
    browser.get(f"{server.url}/docs#/planning")
    wait = WebDriverWait(browser, 60)
    block = wait.until(
        ec.presence_of_element_located((By.ID, "operations-planning-post_plan_v1_plan_post"))
    )
    block.find_element(By.CSS_SELECTOR, ".opblock-summary").click()
    wait.until(lambda _: block.find_elements(By.CSS_SELECTOR, ".try-out__btn"))
    block.find_element(By.CSS_SELECTOR, ".try-out__btn").click()
    body = wait.until(lambda _: block.find_element(By.CSS_SELECTOR, "textarea.body-param__text"))
    assert '"height": 0.2' in body.get_attribute("value")  # the paper's case, the first example
    block.find_element(By.CSS_SELECTOR, "button.execute").click()
    status = WebDriverWait(browser, 180).until(
        lambda _: block.find_elements(
            By.CSS_SELECTOR, ".live-responses-table .response .response-col_status"
        )
    )
    assert status[0].text.strip() == "200"
    pre = block.find_element(By.CSS_SELECTOR, ".live-responses-table .response-col_description pre")
    plan = json.loads(pre.get_attribute("textContent"))  # the response body Swagger UI shows
    assert plan["feasible"] is True
    assert plan["request"]["obstacle"] == {"height": 0.2, "width": 0.05, "distance": 1.0}
    assert len(plan["trajectory"]["t"]) > 1000 and plan["step_over"]["step_length"] > 0.3
    assert_only_from(server, browser)


def test_redoc_renders_every_operation_from_the_service_only(
    browser: Any, server: LocalServer, spec: dict[str, Any]
) -> None:
    browser.get(f"{server.url}/redoc")
    wait = WebDriverWait(browser, 60)
    wait.until(ec.presence_of_element_located((By.CSS_SELECTOR, ".api-content h1")))
    assert browser.find_element(By.CSS_SELECTOR, ".api-content h1").text.startswith("stepover")
    text = browser.find_element(By.TAG_NAME, "body").text
    for _, path, summary in operations(spec):
        assert summary in text, (path, summary)
    assert any(u.endswith("/redoc.standalone.js") for u in resource_urls(browser))
    assert_only_from(server, browser)
    # the page says what it is and how to reach the service (nothing blank, no error box)
    assert "Something went wrong" not in text
