"""Golden plans: the paper's case and the 7 x 5 grid give the documents they gave before.

tests/golden/plans.json holds a digest of each plan document (every wall-clock figure left
out: tests/golden/digests.py) or refusal, recorded on the code before issue 25's re-layout
and checked since: a change of layout, naming or order of computation must not change a
single published number. A change that is meant to change plans records new digests
(``python -m tests.golden.digests --write``) and says why in its commit (once so far: the
second stage's NLP built on its structure's canonical window, issue 26, which moved the 20
optimised plans by at most one unit of their last published digit). Refinement is not
among the cases (a refined plan may change; tests/test_refine.py). A plan depends on its
request only, not on which test planned what before it.
"""

from __future__ import annotations

import pytest
from golden.digests import cases, digest_of, load, timed_out
from plans import planned

import planner
from planner.errors import Problem

STORED = load()
CASES = cases()
# Refused at the second stages' deadline (27 s of the default budget; what the refusal
# says depends on how far Ipopt got): planned here with this budget (s), and only the
# refusal compared. `python -m tests.golden.digests` plans them with the default budget.
DEADLINE_BOUND = {"grid_0.30x0.10": 3.0}


def test_every_case_has_a_stored_digest() -> None:
    assert set(STORED) == set(CASES)


@pytest.mark.parametrize("name", sorted(set(CASES) - set(DEADLINE_BOUND)))
def test_the_plan_is_unchanged(name: str) -> None:
    outcome = planned(CASES[name])
    got, want = digest_of(outcome), STORED[name]
    if timed_out(outcome):
        assert got.split(":")[0] == want.split(":")[0] == "refused"
        return
    assert got == want, f"{name}: the plan document changed"


@pytest.mark.parametrize("name", sorted(DEADLINE_BOUND))
def test_a_refusal_at_the_deadline_is_still_a_refusal(name: str) -> None:
    assert STORED[name].startswith("refused:")
    with pytest.raises(Problem) as exc:
        planner.plan(CASES[name], second_stage_budget_s=DEADLINE_BOUND[name])
    assert exc.value.slug == "obstacle-infeasible"
    assert timed_out(exc.value), exc.value.extra.get("second_stage")


def test_a_changed_number_changes_the_digest() -> None:
    outcome = planned(CASES["paper"])
    doc = outcome.document()
    before = digest_of(outcome)

    class Changed:
        def document(self):
            d = dict(doc)
            d["step_over"] = {**d["step_over"], "step_length": d["step_over"]["step_length"] + 1e-6}
            return d

    assert digest_of(Changed()) != before
    assert digest_of(outcome) == before  # the digest leaves the cached plan as it was
