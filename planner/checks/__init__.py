"""Checks on the final motion: what every returned plan satisfies at every sample.

Every leg outline (thigh, shank, foot; both legs) outside the safety boundary, knees at
least q_min, no sole under the floor, the multibody ZMP inside the support region, and —
the robot's limits — every joint within its range, its speed limit and its torque limit.
:func:`planner.checks.verify.verify` measures the diagnostics and refuses the plan (an
``obstacle-infeasible`` problem) at the first violated property, naming the joint, the
limit, the time and by how much. Modules: :mod:`~planner.checks.support` (the support
region), :mod:`~planner.checks.clearance` (the legs and the safety boundary),
:mod:`~planner.checks.joints` (ranges, speeds, torques), :mod:`~planner.checks.verify`
(every check, in order).
"""
