"""Polynomials through boundary and intermediate conditions (used by eqs. 5-7).

The paper's ankle (7th order, eq. 5), hip-height (6th order, eq. 6) and adapter (6th
order, eq. 7) trajectories are all "the polynomial of degree n that meets n + 1 linear
conditions on values and derivatives at given times". Times are normalised to
[0, 1] over the fitted span, so the linear systems stay well conditioned.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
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
        return _horner(tau, c) / (self.t1 - self.t0) ** order

    @property
    def degree(self) -> int:
        return int(self.coef.size - 1)


def _horner(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """np.polynomial.polynomial.polyval(x, c) for float x and 1-D float c: its Horner
    steps, c0 = c[-i] + c0 * x, with the same operations (in place, and without its
    argument checks: the plan evaluates a few hundred polynomials, most on short spans,
    where those and the temporaries are a good part of the cost)."""
    c0 = c[-1] + x * 0
    for i in range(2, len(c) + 1):
        c0 *= x
        c0 += c[-i]
    return c0


def fit(t0: float, t1: float, conds: list[Condition]) -> Poly:
    """The polynomial of degree len(conds) − 1 meeting every condition exactly."""
    if t1 <= t0:
        raise ValueError("empty polynomial span")
    n = len(conds)
    h = t1 - t0
    tau = np.array([(c.t - t0) / h for c in conds])
    k = np.array([c.order for c in conds])
    rhs = np.array([c.value * h**c.order for c in conds])
    # Row r: d^k/dτ^k τ^i = i! / (i − k)! τ^(i − k) for i >= k, else 0.
    i = np.arange(n)
    e = i[None, :] - k[:, None]
    M = np.where(e >= 0, _falling(n)[k] * tau[:, None] ** np.maximum(e, 0), 0.0)
    return Poly(t0, t1, np.linalg.solve(M, rhs))


@lru_cache(maxsize=16)
def _falling(n: int) -> np.ndarray:
    """[k, i] -> i! / (i − k)! (0 for i < k), for k, i < n."""
    return np.array(
        [[factorial(i) / factorial(i - k) if i >= k else 0.0 for i in range(n)] for k in range(n)]
    )


def boundary(t: float, p: float, v: float = 0.0, a: float = 0.0) -> list[Condition]:
    """Position, velocity and acceleration at one time."""
    return [Condition(t, 0, p), Condition(t, 1, v), Condition(t, 2, a)]
