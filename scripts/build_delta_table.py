"""Rebuild the shipped δ_DS table (paper §IV.A, eq. 4): ``planner/data/delta_ds.json``.

"The value of this parameter originates from a previously stored table containing an
estimate for different step-lengths created by the pattern generator, for which a
specific step-time has to be chosen." The table is built by ``planner.chain.delta.build_table``
(the first preview loop over the step-over gait, one row per step length) for the key of
the built-in ``hrp2`` robot with every request default: that is the key
``planner.chain.delta.table_for`` looks for before building a table at run time. The text is
``planner.chain.delta.table_to_json`` (sorted keys, fixed indent): rebuilding with unchanged
code gives the same bytes.

Run from the repository root: ``python scripts/build_delta_table.py [--check]``.
``--check`` writes nothing and exits 1 when the file is missing or differs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from planner.answer.schemas import PlanRequest, to_problem
from planner.chain.delta import build_table, table_key, table_to_json

OUT = Path(__file__).resolve().parent.parent / "planner" / "data" / "delta_ds.json"
# Any obstacle: the key depends on the robot, the sample time, the preview weights and
# the gait's step times and ZMP roll, not on the obstacle.
DEFAULT_REQUEST = {"obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0}}


def table_text() -> str:
    key = table_key(to_problem(PlanRequest.model_validate(DEFAULT_REQUEST)))
    return table_to_json(build_table(key))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare instead of writing")
    args = ap.parse_args()
    text = table_text()
    if args.check:
        same = OUT.exists() and OUT.read_text() == text
        print(f"{OUT}: {'up to date' if same else 'differs from a fresh build'}")
        return 0 if same else 1
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text)
    print(f"wrote {OUT} ({text.count(chr(10))} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
