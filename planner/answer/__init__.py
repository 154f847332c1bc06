"""The request as it arrives and the answer as it leaves.

:mod:`~planner.answer.schemas` (the request's pydantic models, converted to the core's
:class:`planner.problem.Problem` in one place), :mod:`~planner.answer.plan` (the
:class:`~planner.answer.plan.Plan` the pipeline returns, and its plan document),
:mod:`~planner.answer.document` (the document's pydantic models, for the OpenAPI spec),
:mod:`~planner.answer.figures` and :mod:`~planner.answer.animation` (the pictures).
The CLI and the HTTP service share them.
"""
