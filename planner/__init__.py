"""stepover: dynamic stepping over large obstacles (Verrelst et al., HRP-2, sagittal plane).

Entry points (see :mod:`planner.api`): :func:`plan` (request → Plan, whose ``document()``
is the contract's plan document) and :func:`check_feasibility` (request → report).
``planner.feasibility`` is the §IV.A module, hence the entry point's longer name.
"""

from planner.api import dumps, parse_request, plan
from planner.api import feasibility as check_feasibility
from planner.errors import Problem

__all__ = ["Problem", "check_feasibility", "dumps", "parse_request", "plan"]
