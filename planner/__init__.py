"""stepover: dynamic stepping over large obstacles (Verrelst et al., HRP-2, sagittal plane).

Entry points: :func:`plan` and :func:`feasibility` (see :mod:`planner.api`).
"""

from planner.api import dumps, feasibility, parse_request, plan
from planner.errors import Problem

__all__ = ["Problem", "dumps", "feasibility", "parse_request", "plan"]
