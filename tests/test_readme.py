"""The README is the front door (issue 11): short, two Quick start commands, the test
command the one .ci/run calls, and links that resolve."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def quick_start_commands() -> list[str]:
    section = README.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```bash\n(.*?)\n```", section, flags=re.S)


def test_quick_start_has_the_service_then_the_tests() -> None:
    serve, tests = quick_start_commands()  # exactly two
    for cmd in (serve, tests):
        assert "\n" not in cmd and cmd.startswith("python3 -m venv .venv && ")
    assert "stepover serve" in serve
    assert tests.endswith(".venv/bin/python -m pytest -q")
    assert "python3.11" not in README  # any python3 >= 3.11 (pyproject's requires-python)


def test_ci_calls_the_readme_test_command() -> None:
    ci = (ROOT / ".ci" / "run").read_text()
    assert re.search(r"^python -m pytest -q$", ci, flags=re.M)
    assert "# Browser tests: Debian chromium + chromedriver" in ci


def test_readme_is_short_and_its_links_resolve() -> None:
    assert len(README.splitlines()) < 220 and len(README.encode()) < 15_000
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", README)
    assert {"docs/plan.png", "docs/method.md", "docs/performance.md", "docs/decisions.md"} <= set(
        links
    )
    for link in links:
        assert (ROOT / link).is_file(), link
    method = (ROOT / "docs" / "method.md").read_text()
    assert "## Two stages: the analytic chain and the executable-motion optimisation" in method
