"""The δ_DS table (paper §IV.A, eq. 4): where the pattern generator puts the hip in the
straddling double support, as a fraction of the step length.

"The value of this parameter originates from a previously stored table containing an
estimate for different step-lengths created by the pattern generator, for which a
specific step-time has to be chosen." We build it with our own first preview loop: for
each step length, the step-over gait (approach, step before, first leg over, straddle,
second leg over, step after, closing) with the chosen step times, its ZMP reference,
and the cart-table CoG at the middle of the straddle: δ_DS = (X_h − X_r) / X_aDS with
X_h the hip (CoG − standing offset). The table for the built-in robot at the default
times ships as ``data/delta_ds.json`` (``scripts/build_delta_table.py`` rebuilds it);
other robots or times get theirs computed on first use (about 1 ms a row), and cached.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from functools import lru_cache
from importlib import resources

import numpy as np

from planner.chain.feasibility import Feasibility, solve
from planner.chain.footholds import build_gait, sample_times, zmp_reference
from planner.chain.motion import standing_cog_offset
from planner.chain.preview import gains_for, preview, preview_gains
from planner.problem import Problem, Side, StepTimes, other

LENGTHS = tuple(round(0.20 + 0.025 * i, 4) for i in range(41))  # m, 0.20 .. 1.20
REAR_X = 0.6  # m, where the table's rear foot stands (δ does not depend on it: linearity)


@dataclass(frozen=True)
class TableKey:
    """What δ_DS depends on: the cart-table, the servo and the gait's timing and shape."""

    zc: float  # m, cart-table height
    T: float  # s
    R: float  # preview jerk weight
    c0: float  # m, the robot's standing CoG offset in front of the hip
    zmp_offset: float  # m, ZMP reference in front of the stance ankle
    roll: float  # m, ZMP roll over the step-over single supports
    times: StepTimes


@dataclass(frozen=True)
class DeltaTable:
    key: TableKey
    lengths: tuple[float, ...]  # m
    delta: tuple[float, ...]  # δ_DS per length

    def __call__(self, step_length: float) -> float:
        return float(np.interp(step_length, self.lengths, self.delta))


def delta_at(key: TableKey, L: float) -> float:
    """δ_DS of one step length from the first preview loop (see module docstring)."""
    first: Side = "right"
    x_r, nominal = REAR_X, 0.2
    holds = [
        (first, 0.2, "approach"),
        (other(first), 0.4, "approach"),
        (first, x_r, "approach"),
        (other(first), x_r, "before"),
        (first, x_r + L, "first_over"),
        (other(first), x_r + L, "second_over"),
        (first, x_r + L + nominal, "after"),
        (other(first), x_r + L + nominal, "closing"),
    ]
    gait = build_gait(holds, key.times, key.zmp_offset, roll=key.roll)  # type: ignore[arg-type]
    t = sample_times(gait.t_end, key.T)
    gains = preview_gains(key.zc, key.T, R=key.R, NL=round(1.6 / key.T))
    cog = preview(gains, zmp_reference(gait, t)).x
    second = gait.steps[5]
    t_mid = second.t_lift - 0.5 * second.double
    return float((np.interp(t_mid, t, cog) - key.c0 - x_r) / L)


def build_table(key: TableKey) -> DeltaTable:
    return DeltaTable(key, LENGTHS, tuple(round(delta_at(key, L), 6) for L in LENGTHS))


def table_to_json(t: DeltaTable) -> str:
    return json.dumps(asdict(t), indent=1, sort_keys=True) + "\n"


def _shipped() -> DeltaTable | None:
    try:
        raw = resources.files("planner").joinpath("data/delta_ds.json").read_text()
    except FileNotFoundError:
        return None
    d = json.loads(raw)
    k = d["key"]
    key = TableKey(**{**k, "times": StepTimes(**k["times"])})
    return DeltaTable(key, tuple(d["lengths"]), tuple(d["delta"]))


@lru_cache(maxsize=16)
def table_for(key: TableKey) -> DeltaTable:
    """The shipped table when it was built for this key, else a freshly built one."""
    shipped = _shipped()
    if shipped is not None and shipped.key == key:
        return shipped
    return build_table(key)


def check_feasibility(problem: Problem) -> Feasibility:
    """§IV.A with the δ_DS table of this robot, step times and preview settings."""
    return solve(problem, table_for(table_key(problem)))


def table_key(problem: Problem) -> TableKey:
    g, robot = gains_for(problem), problem.robot
    return TableKey(
        zc=g.zc,
        T=g.T,
        R=g.R,
        c0=round(standing_cog_offset(robot), 6),
        zmp_offset=round(0.5 * (robot.foot.toe - robot.foot.heel), 6),
        roll=problem.gait.zmp_roll,
        times=problem.gait.times,
    )
