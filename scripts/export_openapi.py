"""Regenerate openapi/openapi.json from the app (default settings, environment ignored).

    python scripts/export_openapi.py          # write the file
    python scripts/export_openapi.py --check  # exit 1 if the committed file is stale

The output is deterministic (sorted keys, fixed indent), so the committed file only changes
when the API does; tests/test_api_unit.py fails when it is stale.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a checkout without installing

from app.main import create_app  # noqa: E402
from app.openapi import dumps_openapi  # noqa: E402
from app.settings import defaults  # noqa: E402

TARGET = ROOT / "openapi" / "openapi.json"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only compare, do not write")
    args = ap.parse_args()
    text = dumps_openapi(create_app(defaults()).openapi())
    if args.check:
        current = TARGET.read_text() if TARGET.exists() else ""
        if current != text:
            print(f"{TARGET} is stale; run python scripts/export_openapi.py", file=sys.stderr)
            return 1
        return 0
    TARGET.parent.mkdir(parents=True, exist_ok=True)
    TARGET.write_text(text)
    print(f"wrote {TARGET.relative_to(ROOT)} ({len(text)} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
