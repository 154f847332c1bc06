"""The planner's top: the chain of Fig. 8 stage by stage, the attempts, the second stages.

:mod:`~planner.pipeline.stages` (the chain for one straddle, each stage a typed function),
:mod:`~planner.pipeline.attempts` (the attempt policy: straddles, timings, iteration
shares), :mod:`~planner.pipeline.second_stages` (the second stage's starts in turn),
:mod:`~planner.pipeline.run` (:func:`run`: the attempts, the budget, the refusal; and
:func:`feasibility_report`).

``planner.answer.plan.Plan``, ``run``, ``feasibility_report``, ``check_feasibility`` and
``gait_for`` stay importable from here, as before the pipeline became a package.
"""

from planner.answer.plan import FeasibilityReport, Plan
from planner.chain.delta import check_feasibility
from planner.chain.footholds import gait_for
from planner.pipeline.run import SECOND_STAGE_BUDGET_S, feasibility_report, run

__all__ = [
    "SECOND_STAGE_BUDGET_S",
    "FeasibilityReport",
    "Plan",
    "check_feasibility",
    "feasibility_report",
    "gait_for",
    "run",
]
