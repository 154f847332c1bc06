"""Regenerate docs/viewer.png: the viewer showing the paper's case, taken by headless Chromium.

    python scripts/viewer_screenshot.py               # docs/viewer.png
    python scripts/viewer_screenshot.py -o shot.png   # elsewhere

Starts ``stepover serve`` on a free 127.0.0.1 port, opens /viewer, plans the paper's case
(0.20 x 0.05 m, 1.0 m ahead) and saves the page at the first leg's half-way point over the
obstacle. Needs Debian's chromium and chromium-driver and Selenium (as the browser tests).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

from app.localserver import LocalServer  # noqa: E402
from tests.test_viewer import start_chromium  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default=str(ROOT / "docs" / "viewer.png"))
    ap.add_argument("--width", type=int, default=1400)
    ap.add_argument("--height", type=int, default=1480)
    args = ap.parse_args()

    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    env = {"STEPOVER_WORKERS": "1", "STEPOVER_WARM_REFINE": "false"}
    profile = tempfile.mkdtemp(prefix="stepover-chromium-")
    with LocalServer(env) as server:
        driver = start_chromium(profile, args.width, args.height)
        try:
            driver.get(server.url + "/viewer")
            driver.find_element(By.ID, "submit").click()
            body = driver.find_element(By.TAG_NAME, "body")
            WebDriverWait(driver, 60).until(lambda _: body.get_attribute("data-state") == "plan")
            time.sleep(0.3)  # let the last frame paint
            Path(args.output).parent.mkdir(parents=True, exist_ok=True)
            driver.save_screenshot(args.output)
        finally:
            driver.quit()
            shutil.rmtree(profile, ignore_errors=True)
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
