"""The planner's second stage: an optimal control problem that makes a motion executable.

The paper's chain (§IV, Fig. 8) plans the crossing with heuristics — P1/P2 points, a
hip-height polynomial (eq. 6), a local adapter (eqs. 7-9) — that know nothing of the
robot's joint ranges, speeds or torques. On HRP-2 its plan for the paper's own case asks
the trailing hip for 15° more extension than it has and 2.2x its speed limit. Here the
crossing is posed again as a nonlinear program (CasADi, Ipopt) whose constraints are the
robot's true limits, warm-started from a motion of the chain's plan:

- warm start: plain low swings over the boundary on the chain's hip height
  (:func:`planner.chain.motion.low_crossing_swings`,
  :func:`planner.pipeline.second_stages.low_start`; by default), or the chain's motion
  (where the low swings fail, or on request), its swings low-pass filtered (the
  adapter's corrections kink them at single samples, which no smooth correction
  removes); the order is :mod:`planner.pipeline.second_stages`'; where it overstretches a
  leg, a first solve without the ZMP and torque rows makes it
  kinematically valid;
- motion: the chain's nine coordinates y = (hip x, hip z, trunk pitch, and per leg ankle
  x, ankle z, foot angle) *plus a correction* δ(t), a quartic B-spline per coordinate
  over the window of :func:`planner.optimisation.window.window_for` (the step before the
  obstacle to the step after it). Hip and trunk corrections are free inside the window
  (zero with three derivatives at its ends: the motion joins the chain's plan up to the
  jerk); an ankle's only where the basis lies inside that leg's swing over the obstacle,
  so a stance foot stays exactly on its foothold, flat, a swing lands where the chain
  lands it, and the steps before and after keep the chain's swings;
- rows at 5 ms samples of the window ("nodes"), each evaluated from the samples before,
  at and after it by the same second differences the checks use, so that a row at a
  node *is* the check at that sample: the multibody ZMP inside the support region less
  a margin (§III), every joint within its range (the knee also above q_min, §IV.A),
  every joint speed and torque within the robot's limit times ``limit_share``, the swing
  soles above the floor, and every leg outline point on the safe side of a separating
  line of the safety boundary (eq. 3's boundary; the line per node and leg part is
  chosen from the current motion, a parameter);
- cost: joint speeds and ankle heights (smoothness, and swing feet no higher than they
  need), plus a small pull to the chain's motion.

Modules: :mod:`~planner.optimisation.window` (the window and its phases),
:mod:`~planner.optimisation.grid` (options, spline, nodes), :mod:`~planner.optimisation.rows`
(the rows at one node), :mod:`~planner.optimisation.nlp` (the NLP and its derivatives, built
once per robot, sample time and phase structure, cached, and called again for every
request; the one cache of built solvers), :mod:`~planner.optimisation.callback` (Ipopt's
iteration callback: deadlines, stalls, met rows), :mod:`~planner.optimisation.solve` (a
request's parameters, the solves, the motion), :mod:`~planner.optimisation.second_stage`
(one start's solves and the checks, or the refusal) and :mod:`~planner.optimisation.refine`
(the same problem run on a returned plan, when the caller asks for it). Nothing here is
imported before a plan needs it: CasADi loads with the first solve.

After each solve the rows are evaluated at every 5 ms sample of the window, not only at
the nodes; where one breaks between nodes (or a leg outline touches the boundary), the
bounds of the nodes around are tightened, the separating lines chosen again, and it is
solved again from the previous solution, its multipliers included (rounds, see
:mod:`~planner.optimisation.solve`). The motion is then checked by
the same checks as every plan (:mod:`planner.checks`).
"""
