"""Re-optimisation of the step-over as a nonlinear program (CasADi, Ipopt).

The analytic planner (paper §IV) approximates what matters — the cart-table ZMP with a
second preview loop instead of the multibody ZMP, a collision check and a local adapter
instead of clearance, a hip-height polynomial instead of knee reach. Here the crossing,
from the lift-off of the step before the obstacle to the touch-down of the step after
it, is posed again with those as constraints and the analytic plan as warm start:

- :mod:`planner.refine.grid`: the window and the spline time grid;
- :mod:`planner.refine.variables`: the decision variables;
- :mod:`planner.refine.constraints`: the constraints;
- :mod:`planner.refine.costs`: the cost and its weights;
- :mod:`planner.refine.formulation`: the NLP assembled and the Ipopt solver, built once
  per structure and cached;
- :mod:`planner.refine.data`: a request's parameters and row bounds from the analytic plan;
- :mod:`planner.refine.driver`: from a plan to a refined plan (or the analytic one).

Entry points: :func:`refine_plan` (a request's ``"refine": {"enabled": true,
"max_wall_time": S}``) and :func:`warmup` (build the solver at a worker's start).
"""

from planner.refine.driver import refine_plan, warmup

__all__ = ["refine_plan", "warmup"]
