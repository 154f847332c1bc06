"""The planner's second stage: an optimal control problem that makes a motion executable.

The paper's chain (§IV, Fig. 8) plans the crossing with heuristics — P1/P2 points, a
hip-height polynomial (eq. 6), a local adapter (eqs. 7-9) — that know nothing of the
robot's joint ranges, speeds or torques. On HRP-2 its plan for the paper's own case asks
the trailing hip for 15° more extension than it has and 2.2x its speed limit. Here the
crossing is posed again as a nonlinear program (CasADi, Ipopt) whose constraints are the
robot's true limits, with the chain's motion as the warm start:

- motion: the chain's nine coordinates y = (hip x, hip z, trunk pitch, and per leg ankle
  x, ankle z, foot angle) *plus a correction* δ(t), a quartic B-spline per coordinate
  over the window of :func:`planner.refine.grid.window_for` (the step before the
  obstacle to the step after it). Hip and trunk corrections are free inside the window
  (zero with three derivatives at its ends: the motion joins the chain's plan up to the
  jerk); an ankle's only where the basis lies inside that leg's swing, so a stance foot
  stays exactly on its foothold, flat, and a swing lands where the chain lands it;
- rows at 5 ms samples of the window ("nodes"), each evaluated from the samples before,
  at and after it by the same second differences the checks use, so that a row at a
  node *is* the check at that sample: the multibody ZMP inside the support region less
  a margin (§III), every joint within its range (the knee also above q_min, §IV.A),
  every joint speed and torque within the robot's limit times ``limit_share``, the swing
  soles above the floor, and every leg outline point on the safe side of a separating
  line of the safety boundary (eq. 3's boundary; the line per node and leg part is
  chosen from the current motion, a parameter);
- cost: joint accelerations and speeds (smoothness, and swing feet no higher than they
  need), plus a small pull to the chain's motion.

Modules: :mod:`~planner.executable.grid` (window, spline, nodes, options),
:mod:`~planner.executable.rows` (the rows at one node), :mod:`~planner.executable.nlp`
(the NLP and its derivatives, built once per robot, sample time and step times, cached),
:mod:`~planner.executable.solve` (a request's parameters, the solves, the motion).

The solution is resampled at every 5 ms sample and checked by the same checks as every
plan (:mod:`planner.checks`); where a leg outline still touches the boundary between
nodes, the separating lines are chosen again from the new motion and it is solved again
(at most ``ExecOptions.rounds`` times).
"""

from planner.executable.grid import ExecOptions
from planner.executable.nlp import formulation_for
from planner.executable.solve import Outcome, make_executable

__all__ = ["ExecOptions", "Outcome", "formulation_for", "make_executable"]
