"""Golden plans: the paper's case and the 7 x 5 grid give the documents they gave before.

tests/golden/plans.json holds a digest of each plan document (every wall-clock figure left
out: tests/golden/digests.py) or refusal, recorded on the code before issue 25's re-layout
and checked since: a change of layout, naming or order of computation must not change a
single published number. A change that is meant to change plans records new digests
(``python -m tests.golden.digests --write``) and says why in its commit. Refinement is not
among the cases (a refined plan may change; tests/test_refine.py).
"""

from __future__ import annotations

import pytest
from golden.digests import cases, digest_of, load, timed_out
from plans import planned

import planner
import planner.api
from planner.errors import Problem

STORED = load()
CASES = cases()
# Refused at the second stages' deadline (27 s of the default budget; what the refusal
# says depends on how far Ipopt got): planned here with this budget (s), and only the
# refusal compared. `python -m tests.golden.digests` plans them with the default budget.
DEADLINE_BOUND = {"grid_0.30x0.10": 3.0}


@pytest.fixture(scope="module", autouse=True)
def _recorded_state():
    """The process state the digests were recorded in: warmed up as a service worker is
    (planner.api.warmup). A built NLP keeps the exact window of the request that built it
    (its phases' durations differ from another obstacle's by about 1e-15 s, which can move a
    solve's last published digits): one built first from another obstacle by an earlier
    test is dropped and built again as the warm-up builds it. (Found with this test; the
    service's warm-up always builds from the same request, issue 26 makes it independent.)"""
    from planner.chain.delta import check_feasibility
    from planner.chain.footholds import gait_for
    from planner.optimisation import nlp
    from planner.optimisation.window import WindowOptions, window_for

    req = planner.api.parse_request({"obstacle": planner.api.WARMUP_OBSTACLE})
    problem = planner.api._problem(req)
    warm = window_for(gait_for(problem, check_feasibility(problem)), WindowOptions())
    with nlp._CACHE_LOCK:
        for key, form in list(nlp._CACHE.items()):
            mine = key[0] == problem.robot and form.window.structure() == warm.structure()
            if mine and form.window != warm:
                del nlp._CACHE[key]
    planner.api.warmup()
    yield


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
