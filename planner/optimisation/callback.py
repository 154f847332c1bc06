"""Ipopt iteration callbacks (CasADi's ``iteration_callback`` option) of the second stage
(:mod:`planner.optimisation.nlp`; the refinement runs the same solvers).

Ipopt calls one after every iteration with nlpsol's outputs (x, f, g and the
multipliers); it returns [0] to go on, [1] to stop (``User_Requested_Stop``). Ipopt's own
wall-time limit is fixed when the solver is built; a request's deadline is not, so the
callback carries it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

G_OUT = list(ca.nlpsol_out()).index("g")  # the constraints' values among the inputs


class IterationCallback(ca.Callback):  # type: ignore[misc]
    """The signature of an nlpsol iteration callback, and a deadline: subclasses set
    their state, call ``construct`` and implement ``eval``."""

    # The clock deadlines are read on: a test injects one of its own, so that how many
    # iterations fit before a deadline does not depend on the machine's speed.
    clock: Callable[[], float] = staticmethod(time.perf_counter)

    def __init__(self, nx: int, ng: int) -> None:
        ca.Callback.__init__(self)
        self.nx, self.ng = nx, ng
        self.deadline = math.inf  # a value of ``clock``; past it Ipopt is stopped
        self.last: float | None = None  # time of the previous callback

    def arm(self, deadline: float | None) -> None:
        """Before a solve: its deadline (None: none)."""
        self.deadline = math.inf if deadline is None else deadline
        self.last = None

    def out_of_time(self) -> bool:
        """True when the next iteration, as long as the last one, would end past the
        deadline: the budget is then kept instead of overrun by one iteration."""
        now = self.clock()
        step = now - self.last if self.last is not None else 0.0
        self.last = now
        return now + step > self.deadline

    @staticmethod
    def violation(arg: Any, lbg: np.ndarray, ubg: np.ndarray) -> float:
        """The iterate's largest row violation (0 when every row is met)."""
        g = np.asarray(arg[G_OUT]).reshape(-1)
        return float(np.max(np.maximum(lbg - g, g - ubg), initial=0.0))

    def get_n_in(self) -> int:
        return int(ca.nlpsol_n_out())

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return str(ca.nlpsol_out(i))

    def get_name_out(self, i: int) -> str:
        return "ret"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg: Any) -> Any:  # pragma: no cover - subclasses implement it
        raise NotImplementedError
