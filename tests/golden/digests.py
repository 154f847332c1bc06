"""Digests of plan documents (wall-clock figures left out) for the golden test.

A plan's digest is the SHA-256 of its canonical JSON as the service sends it with
``?timings=false`` (``app.render.without_timings``: every wall-clock figure left out); a
refusal's is that of its problem document, which has none. Two runs of the same code on
the same machine give the same digests; any change to a plan changes its digest.

    python -m tests.golden.digests --write    # record tests/golden/plans.json
    python -m tests.golden.digests            # compare, one line per case
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path
from typing import Any

import orjson

import planner
import planner.api
from app.render import without_timings
from planner.errors import Problem

HERE = Path(__file__).parent
STORE = HERE / "plans.json"
HEIGHTS = (0.02, 0.05, 0.10, 0.15, 0.20, 0.25, 0.30)
WIDTHS = (0.02, 0.05, 0.10, 0.20, 0.30)
# The paper's case (3 cm margins, the default, written out: the same request as the
# grid's 0.20 x 0.05 m and the tests' PAPER_REQUEST, so that the suite plans it once).
PAPER = {
    "obstacle": {"height": 0.2, "width": 0.05, "distance": 1.0},
    "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
}


def grid_request(h: float, w: float) -> dict[str, Any]:
    """The 7 x 5 grid's request (bench/grid.py): 1.0 m ahead, 3 cm margins, HRP-2."""
    return {
        "obstacle": {"height": h, "width": w, "distance": 1.0},
        "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
    }


def cases() -> dict[str, dict[str, Any]]:
    """Every golden case by name: the paper's case (six ways) and the HRP-2 grid."""
    out = {
        "paper": PAPER,
        "paper_left_first": {**PAPER, "first_leg": "left"},
        "paper_limits_report": {**PAPER, "limits": "report"},
        "paper_swings_chain": {**PAPER, "swings": "chain"},
        "paper_swings_low": {**PAPER, "swings": "low"},
        "talos_paper": {**PAPER, "robot": "talos"},
    }
    for h in HEIGHTS:
        for w in WIDTHS:
            out[f"grid_{h:.2f}x{w:.2f}"] = grid_request(h, w)
    return out


def digest_of(outcome: Any) -> str:
    """``plan:<sha>`` for a Plan, ``refused:<sha>`` for the Problem of a refusal."""
    if isinstance(outcome, Problem):  # a refusal carries no wall-clock figure
        doc, kind = outcome.document(), "refused"
    else:  # the plan as ?timings=false sends it
        doc, kind = without_timings(outcome.document()), "plan"
    blob = orjson.dumps(doc, option=orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_SORT_KEYS)
    return f"{kind}:{hashlib.sha256(blob).hexdigest()}"


def digest(request: dict[str, Any]) -> str:
    """The digest of a request's plan or refusal."""
    try:
        return digest_of(planner.plan(request))
    except Problem as exc:
        return digest_of(exc)


def timed_out(outcome: Any) -> bool:
    """A refusal whose second stage ended at its deadline: what it says depends on the
    machine's speed (how far Ipopt got), so only the refusal itself is compared."""
    if not isinstance(outcome, Problem):
        return False
    s = outcome.extra.get("second_stage") or {}
    return s.get("status") in ("max_time", "out_of_time")


def load() -> dict[str, str]:
    return json.loads(STORE.read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--write", action="store_true", help="record the digests")
    ap.add_argument("--only", help="cases whose name contains this")
    args = ap.parse_args()
    planner.api.warmup()
    stored = load() if STORE.exists() else {}
    got: dict[str, str] = {}
    for name, req in cases().items():
        if args.only and args.only not in name:
            continue
        got[name] = digest(req)
        same = "new" if name not in stored else ("same" if stored[name] == got[name] else "CHANGED")
        print(f"{name}: {got[name][:20]} {same}", flush=True)
    if args.write:
        known = set(cases())
        merged = {k: v for k, v in {**stored, **got}.items() if k in known}
        STORE.write_text(json.dumps(merged, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
