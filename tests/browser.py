"""Shared helpers for the tests that drive a real browser: Debian's chromium and chromedriver
through Selenium (``.ci/run`` installs both when missing).

Headless as root needs --no-sandbox; the background-networking flags stop Chromium's own
connections (updates, sync, field trials), which this kind of closed lab network refuses and
which would otherwise be counted as the page loading something from another host. Each
driver gets a fresh profile directory. ``chrome()`` never downloads a browser or driver:
Selenium Manager is bypassed by giving it both paths.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from selenium import webdriver
from selenium.webdriver.chrome.service import Service

CHROME_FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-dev-shm-usage",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-default-apps",
    "--disable-extensions",
    "--window-size=1400,1000",
)
INSTALL_HINT = "apt-get install -y chromium chromium-driver (bash .ci/run installs them)"


def browser_paths() -> tuple[str, str]:
    """(chromium, chromedriver); AssertionError with the install command when missing."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    assert chromium and driver, f"no chromium/chromedriver on PATH: {INSTALL_HINT}"
    return chromium, driver


@contextmanager
def chrome() -> Iterator[Any]:
    """A headless Chromium WebDriver with a fresh profile; quit on exit."""
    chromium, driver_path = browser_paths()
    profile = tempfile.mkdtemp(prefix="stepover-chrome-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for flag in (*CHROME_FLAGS, f"--user-data-dir={profile}"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=opts, service=Service(executable_path=driver_path))
    driver.set_page_load_timeout(60)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def resource_urls(driver: Any, *, blocked: bool = False) -> list[str]:
    """The URLs the current page has fetched (the document and its resources); with
    ``blocked``, instead those it asked for but never fetched (HTTP status 0: refused by
    the page's Content-Security-Policy, or unreachable)."""
    urls: list[str] = driver.execute_script(
        "const r = performance.getEntriesByType('resource');"
        "return arguments[0] ? r.filter(e => e.responseStatus === 0).map(e => e.name)"
        ": [location.href].concat(r.filter(e => e.responseStatus !== 0).map(e => e.name))",
        blocked,
    )
    return urls


def console_errors(driver: Any) -> list[str]:
    """The page's console messages of level SEVERE."""
    return [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]
