"""Polynomials through value/derivative conditions (planner.chain.polynomials; paper eqs. 5-7).

fit(t0, t1, conds) must return the polynomial of degree len(conds) - 1 that meets every
condition. The conditions here are Hermite-type (at each node the value, then optionally the
velocity and the acceleration), which always determine a unique polynomial, so every random
case is solvable; the check evaluates the result with a Horner scheme in t written here.
"""

from __future__ import annotations

from math import factorial

import numpy as np
import pytest

from planner.chain.polynomials import Condition, boundary, fit


def _derivative_at(coef_tau: np.ndarray, t0: float, t1: float, t: float, k: int) -> float:
    """d^k/dt^k of Σ c_i ((t - t0)/h)^i, evaluated term by term."""
    h = t1 - t0
    tau = (t - t0) / h
    total = 0.0
    for i, c in enumerate(coef_tau):
        if i >= k:
            total += c * factorial(i) / factorial(i - k) * tau ** (i - k)
    return total / h**k


def _random_conditions(rng: np.random.Generator) -> tuple[float, float, list[Condition]]:
    t0 = float(rng.uniform(-5.0, 5.0))
    t1 = t0 + float(rng.uniform(0.05, 3.0))
    # inner nodes kept apart (as the paper's mid-swing conditions are): well conditioned
    inner = [[], [rng.uniform(0.25, 0.75)], [rng.uniform(0.2, 0.4), rng.uniform(0.6, 0.8)]]
    nodes = [t0, t1, *(t0 + float(s) * (t1 - t0) for s in inner[int(rng.integers(0, 3))])]
    conds = []
    for i, tn in enumerate(nodes):
        mult = 3 if i < 2 else int(rng.integers(1, 3))  # ends: p, v, a; inside: p (and v)
        if i < 2 and rng.random() < 0.3:
            mult = int(rng.integers(1, 3))
        for order in range(mult):
            conds.append(Condition(float(tn), order, float(rng.normal(0.0, 1.0))))
    rng.shuffle(conds)  # type: ignore[arg-type]
    return t0, t1, conds


def test_fit_meets_every_condition_random() -> None:
    rng = np.random.default_rng(20)
    for _ in range(300):
        t0, t1, conds = _random_conditions(rng)
        p = fit(t0, t1, conds)
        assert p.degree == len(conds) - 1
        assert (p.t0, p.t1) == (t0, t1)
        for c in conds:
            want = c.value
            got_call = float(p(c.t, c.order))
            got_ref = _derivative_at(p.coef, t0, t1, c.t, c.order)
            # the fit is exact up to round-off of the tau-polynomial, whose coefficients
            # give the scale of a k-th derivative in t: max|c| / h^k
            scale = max(1.0, abs(want), float(np.abs(p.coef).max())) / (t1 - t0) ** c.order
            assert got_call == pytest.approx(want, abs=1e-11 * scale), c
            assert got_ref == pytest.approx(want, abs=1e-11 * scale), c


def test_fit_boundary_quintic_known_solution() -> None:
    # Rest-to-rest quintic from 0 to 1 over [0, 1]: p = 10 t^3 - 15 t^4 + 6 t^5 (minimum jerk).
    p = fit(0.0, 1.0, boundary(0.0, 0.0) + boundary(1.0, 1.0))
    np.testing.assert_allclose(p.coef, [0, 0, 0, 10, -15, 6], atol=1e-12)
    # the same over [2, 4] with value 0.3: scaled in time and amplitude
    q = fit(2.0, 4.0, boundary(2.0, 0.0) + boundary(4.0, 0.3))
    t = np.linspace(2.0, 4.0, 11)
    s = (t - 2.0) / 2.0
    np.testing.assert_allclose(q(t), 0.3 * (10 * s**3 - 15 * s**4 + 6 * s**5), atol=1e-14)
    np.testing.assert_allclose(q(t, 1), 0.3 * (30 * s**2 - 60 * s**3 + 30 * s**4) / 2, atol=1e-13)
    assert float(q(3.0, 2)) == pytest.approx(0.0, abs=1e-12)  # symmetric: inflexion at mid


def test_derivatives_match_finite_differences() -> None:
    rng = np.random.default_rng(21)
    t0, t1, conds = 0.5, 1.7, boundary(0.5, 0.1, 0.3, -1.0) + boundary(1.7, -0.2, 0.0, 2.0)
    conds.append(Condition(1.0, 0, float(rng.normal())))
    p = fit(t0, t1, conds)
    t = np.linspace(0.6, 1.6, 7)
    h = 1e-5
    np.testing.assert_allclose(p(t, 1), (p(t + h) - p(t - h)) / (2 * h), rtol=0, atol=1e-6)
    np.testing.assert_allclose(p(t, 2), (p(t + h, 1) - p(t - h, 1)) / (2 * h), rtol=0, atol=1e-5)


def test_boundary_helper() -> None:
    assert boundary(1.5, 0.2, 0.3, 0.4) == [
        Condition(1.5, 0, 0.2),
        Condition(1.5, 1, 0.3),
        Condition(1.5, 2, 0.4),
    ]
    assert [c.value for c in boundary(0.0, 1.0)] == [1.0, 0.0, 0.0]


@pytest.mark.parametrize(("t0", "t1"), [(1.0, 1.0), (2.0, 1.0), (0.0, -1e-3)])
def test_bad_span_raises(t0: float, t1: float) -> None:
    with pytest.raises(ValueError, match="span"):
        fit(t0, t1, boundary(t0, 0.0) + boundary(t1, 1.0))
