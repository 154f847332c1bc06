"""The δ_DS table (planner.chain.delta; paper §IV.A, eq. 4: X_hDS = δ_DS X_aDS).

"The value of this parameter originates from a previously stored table containing an
estimate for different step-lengths created by the pattern generator, for which a specific
step-time has to be chosen." The shipped table (planner/data/delta_ds.json, written by
scripts/build_delta_table.py) must be what build_table gives for its key, and be used for
the default request; any other key (other step times) gets a table of its own.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from planner.answer.schemas import PlanRequest, to_problem
from planner.chain import delta
from planner.chain.delta import table_key
from planner.problem import StepTimes

PAPER = {"obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0}}


def _default_key() -> delta.TableKey:
    return table_key(to_problem(PlanRequest.model_validate(PAPER)))


def _shipped_json() -> dict:
    return json.loads(resources.files("planner").joinpath("data/delta_ds.json").read_text())


@pytest.fixture
def fresh_cache():
    delta.table_for.cache_clear()
    yield
    delta.table_for.cache_clear()


def test_the_table_ships_with_the_package() -> None:
    root = Path(__file__).resolve().parent.parent
    cfg = tomllib.loads((root / "pyproject.toml").read_text())
    assert "data/*.json" in cfg["tool"]["setuptools"]["package-data"]["planner"]
    assert (root / "planner" / "data" / "delta_ds.json").is_file()


def test_shipped_table_is_built_for_the_default_request() -> None:
    shipped = delta._shipped()
    assert shipped is not None
    assert shipped.key == _default_key()
    # the key does not depend on the obstacle (δ_DS is a property of the gait)
    other = {"obstacle": {"height": 0.05, "width": 0.3, "distance": 1.6}, "first_leg": "left"}
    assert table_key(to_problem(PlanRequest.model_validate(other))) == shipped.key


def test_shipped_table_is_reproduced_by_build_table() -> None:
    shipped = delta._shipped()
    assert shipped is not None
    built = delta.build_table(shipped.key)
    assert built.lengths == shipped.lengths
    np.testing.assert_allclose(built.delta, shipped.delta, atol=1e-6, rtol=0)
    # and the JSON file is the module's deterministic text of it
    d = _shipped_json()
    assert d["lengths"] == list(shipped.lengths)
    assert json.loads(delta.table_to_json(built))["key"] == d["key"]


def test_delta_ds_is_near_one_half_and_smooth_in_the_step_length() -> None:
    t = delta._shipped()
    assert t is not None
    L, d = np.asarray(t.lengths), np.asarray(t.delta)
    # 0.20 .. 1.20 m on a 2.5 cm grid (planner.chain.delta.LENGTHS)
    assert L[0] == pytest.approx(0.20) and L[-1] == pytest.approx(1.20)
    np.testing.assert_allclose(np.diff(L), 0.025, atol=1e-9)
    # The cart-table CoG is about halfway between the feet in the straddle (the 2006 planner
    # used a fixed 0.5); the ZMP roll and the short double support move it a little.
    assert np.all((d > 0.4) & (d < 0.6))
    # smooth: no step between neighbouring rows larger than 0.005 (0.2 per m), no change of
    # direction (no ringing), and small second differences
    d1, d2 = np.diff(d), np.diff(d, 2)
    assert np.abs(d1).max() < 0.005
    assert np.all(d1 <= 0) or np.all(d1 >= 0)
    assert np.abs(d2).max() < 1e-3
    # interpolation between the rows is what the feasibility uses
    mid = 0.5 * (L[3] + L[4])
    assert t(mid) == pytest.approx(0.5 * (d[3] + d[4]), abs=1e-12)


def test_table_for_uses_the_shipped_table_for_the_default_key(monkeypatch, fresh_cache) -> None:
    def no_build(key):
        raise AssertionError("the shipped table should have been used")

    monkeypatch.setattr(delta, "build_table", no_build)
    t = delta.table_for(_default_key())
    assert t == delta._shipped()


def test_table_for_builds_a_table_for_another_key(monkeypatch, fresh_cache) -> None:
    calls = []
    real = delta.build_table

    def counting(key):
        calls.append(key)
        return real(key)

    monkeypatch.setattr(delta, "build_table", counting)
    req = {**PAPER, "gait": {"step_times": {"over_single": 1.5, "over_double": 0.1}}}
    key = table_key(to_problem(PlanRequest.model_validate(req)))
    assert key != _default_key()
    assert key.times == replace(StepTimes(), over_single=1.5, over_double=0.1)
    t = delta.table_for(key)
    assert calls == [key]
    assert t.key == key
    shipped = delta._shipped()
    assert shipped is not None
    assert t.lengths == shipped.lengths
    assert np.abs(np.subtract(t.delta, shipped.delta)).max() > 1e-4  # a different gait
    assert all(0.4 < v < 0.6 for v in t.delta)
    # cached: a second call does not build again
    assert delta.table_for(key) is t
    assert len(calls) == 1
