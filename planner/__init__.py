"""stepover: dynamic stepping over large obstacles (Verrelst et al., HRP-2, sagittal plane).

Entry points (see :mod:`planner.api`): :func:`plan` (request → Plan, whose ``document()``
is the contract's plan document) and :func:`check_feasibility` (request → report).
The packages, lowest layer first: ``robot`` (the model and its physics), ``problem``,
``chain`` (the paper's Fig. 8, block by block), ``checks``, ``optimisation`` (the second
stage), ``answer`` (request and plan document), ``pipeline`` (the stages in order);
docs/architecture.md has the map.
"""

from planner.api import dumps, parse_request, plan
from planner.api import feasibility as check_feasibility
from planner.errors import Problem

__all__ = ["Problem", "check_feasibility", "dumps", "parse_request", "plan"]
