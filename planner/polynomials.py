"""Polynomials through boundary and intermediate conditions (used by eqs. 5-7).

The paper's ankle (7th order, eq. 5), hip-height (6th order, eq. 6) and adapter (6th
order, eq. 7) trajectories are all "the polynomial of degree n that meets n + 1 linear
conditions on values and derivatives at given times". Times are normalised to
[0, 1] over the fitted span, so the linear systems stay well conditioned.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np


@dataclass(frozen=True)
class Condition:
    t: float  # s, absolute time
    order: int  # 0 position, 1 velocity, 2 acceleration
    value: float  # in the unit of the quantity (per s^order)


@dataclass(frozen=True, eq=False)
class Poly:
    """p(t) = Σ c_i τ^i with τ = (t − t0) / (t1 − t0)."""

    t0: float  # s
    t1: float  # s
    coef: np.ndarray  # in powers of τ

    def __call__(self, t: np.ndarray | float, order: int = 0) -> np.ndarray:
        tau = (np.asarray(t, dtype=float) - self.t0) / (self.t1 - self.t0)
        c = self.coef
        for _ in range(order):
            c = np.polynomial.polynomial.polyder(c)
        return np.polynomial.polynomial.polyval(tau, c) / (self.t1 - self.t0) ** order

    @property
    def degree(self) -> int:
        return int(self.coef.size - 1)


def fit(t0: float, t1: float, conds: list[Condition]) -> Poly:
    """The polynomial of degree len(conds) − 1 meeting every condition exactly."""
    if t1 <= t0:
        raise ValueError("empty polynomial span")
    n = len(conds)
    h = t1 - t0
    M = np.zeros((n, n))
    rhs = np.empty(n)
    powers = np.arange(n)
    for r, c in enumerate(conds):
        tau = (c.t - t0) / h
        k = c.order
        for i in powers[k:]:
            M[r, i] = factorial(i) / factorial(i - k) * tau ** (i - k)
        rhs[r] = c.value * h**k
    return Poly(t0, t1, np.linalg.solve(M, rhs))


def boundary(t: float, p: float, v: float = 0.0, a: float = 0.0) -> list[Condition]:
    """Position, velocity and acceleration at one time."""
    return [Condition(t, 0, p), Condition(t, 1, v), Condition(t, 2, a)]
