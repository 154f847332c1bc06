"""The straddles a plan may use, in order, and the first second stage's share of the work.

A straddle (§IV.A, :mod:`planner.chain.feasibility`) is sized by two of the gait's options:
the knee bend it keeps (``straddle_knee_min``) and the hip tolerance it allows for
(``hip_tolerance``: the preview loops place the double-support hip only approximately).
The chain (:func:`planner.pipeline.run`) tries the request's tolerance at each knee bend;
where none gives a plan that passes every check, the second stages run straddle by
straddle in the order of :func:`attempts`, the *short* straddles among them, and, where
the request leaves the crossing steps' timing to the planner, the request's straddle
with the crossing steps faster (:data:`CROSSING_TIMES`): the straddle length and the
crossing timing are the second stage's choices, from a short list, each a problem of
its own (the NLP's phase structure is fixed per solver, planner.optimisation.nlp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from planner.problem import CROSSING_TIMES, GaitOptions, Problem

# rad: the straddle knee bends tried in order: 45 deg, then 25 deg for wide obstacles
# (35 and 55 deg were tried too and never rescued a refused case)
STRADDLE_KNEES = (0.7854, 0.4363)
# m: the hip tolerance of the short straddles, tried for the second stage after the
# request's own (see planner.pipeline.run)
SHORT_TOLERANCE = 0.0
# Ipopt iterations the first second stage may take when other straddles wait; the later
# ones use all the time that is left in turn. A count, not a share of the budget: the
# issue's named cases 0.30 x 0.02 and 0.25 x 0.05 m needed 155 and 145 iterations on the
# first straddle (141 and 147 since the outer swings are the chain's, session 9), which
# took 12.7-13.3 s (55 % of 27 s was 14.85) on an idle machine and were lost on the same
# machine under load (iterations of 130 ms instead of 85). The time of 165 iterations on
# the idle machine is about that 55 %, so that the short straddles keep their time there.
# The most any grid obstacle needs on its first straddle is 0.02 x 0.30 m's 163. The 25
# deg straddles' second stages never made a grid obstacle executable that the 45 deg one
# had not.
FIRST_ITERATIONS = 165
# Ipopt iterations the second stage from the low swings may take before the chain's
# motion gets its turn: by default (swings auto and low) and, with swings chain, where
# the chain's motion overstretches a leg (planner.pipeline). On its own, not out of the
# cap above. Since session 12 every optimised grid obstacle is solved from the low swings
# within it (8-39 iterations). Measured when the low swings went first only where the
# chain's motion overstretched a leg: the low swings solved 0.02 x 0.30 and 0.25 x 0.05
# m in 32 and 28 iterations; where they failed (0.25 x 0.10, 0.30 x 0.02 m: stalled at
# 74 and 72) the chain's motion then needs 120 and 141, and with 90 here both took 27.3 s
# on a loaded machine, at the 27 s deadline of the second stages. 40 gave 4-5 s back
# (docs/decisions.md).
LOW_FIRST_ITERATIONS = 40
# Iterations more that a start from the low swings may take past its cap (the one above,
# or what the chain's motion left) once its rows are as good as met
# (planner.optimisation.nlp.GRACE_FLOOR), in that solve or the rounds after it: a start
# that meets the rows only has the cost and the samples between nodes left. 0.25 x 0.10 m
# meets them at 40 (the largest violation 2e-6) and ends executable from the low swings
# at 79 (8-9 s, soles < 1 cm over the boundary) instead of the chain's motion after the
# cap (40 + 120, 15-21 s, soles 0.52 m over); 0.30 x 0.02 m, still 0.17 out at 40, keeps
# its cap. 0.05 x 0.30 m: the chain's motion stalls at 126 iterations, and the low swings
# end executable at 66 of the 39 it left + 50 (22 s on a loaded machine; refused before).
LOW_FIRST_GRACE = 50
# A solve stops once its largest row violation has stayed under
# planner.optimisation.nlp.MET_FLOOR (1e-5) for this many iterations: the motion then meets
# every row, and what Ipopt would do next only lowers the cost (the feet come down by a
# few centimetres) while it brings its barrier down. Every solve but those from the low
# swings of ``swings: low`` (they run until the cost settles). On the grid, low swings
# first: the paper's case in 10 iterations instead of 24 (soles 5 / 7 cm over the
# boundary instead of 2 / 1), every low start in 8-39 instead of 17-79, nothing lost and
# 0.30 x 0.05 m gained (docs/decisions.md).
MET_ITERATIONS = 3
# Where a timing attempt waits, the second stages before it end this share of the budget
# before the request's deadline, so that it has a turn (8.1 s of the default 27): the
# refusals at 2.0 s ran to the deadline; every grid obstacle made executable at its own
# timing took at most 3.4 s (HRP-2) and 15 iterations (Talos), and the rescues at 1.2 s
# 3.1 s. A share, not seconds: with a service budget of 10 s (7 for the second stages) 8 s
# would have left the request's own timing nothing.
TIMING_RESERVE = 0.3


@dataclass(frozen=True)
class Attempt:
    """One straddle the plan may use: a knee bend and the hip tolerance it is sized for,
    and the crossing steps' timing."""

    knee: float  # rad, the straddle's q_min (GaitOptions.straddle_knee_min)
    tolerance: float  # m, the double-support hip x it must tolerate (GaitOptions.hip_tolerance)
    over_single: float | None = None  # s, the crossing single supports; None: the request's

    @property
    def retimed(self) -> bool:
        """The crossing steps at the planner's timing, not the request's."""
        return self.over_single is not None

    def label(self) -> dict[str, float]:
        out = {"knee_min_deg": round(math.degrees(self.knee), 1), "hip_tolerance": self.tolerance}
        if self.over_single is not None:
            out["over_single"] = self.over_single
        return out

    def gait(self, gait: GaitOptions) -> GaitOptions:
        """The request's gait options with this attempt's straddle and timing."""
        times = gait.times
        if self.over_single is not None:
            times = replace(times, over_single=self.over_single)
        return replace(gait, straddle_knee_min=self.knee, hip_tolerance=self.tolerance, times=times)

    def applied(self, problem: Problem) -> Problem:
        """The request's problem planned on this straddle and timing."""
        return replace(problem, gait=self.gait(problem.gait))


def attempts(problem: Problem) -> list[Attempt]:
    """The straddles in the order their second stages run: the request's tolerance at 45
    deg, the short straddle at 45 deg, the request's straddle at each of CROSSING_TIMES
    (where the request leaves the timing free and the limits are enforced), then the
    request's tolerance and the short straddle at 25 deg (whose second stages never made a
    grid obstacle executable that the 45 deg ones had not: FIRST_ITERATIONS).

    The hip tolerance sizes the straddle for a hip that the preview loops place only
    approximately (§IV.A, δ_DS); a second stage's motion is checked at every sample
    instead, so a straddle sized for the exact hip (shorter: the rear foot nearer the
    obstacle) is as safe there. On the grid it made 0.15 x 0.05 and 0.25 x 0.02 m
    executable, whose second stage failed on the request's straddle; tried first, it
    took the paper's case from 11 to 216 iterations and lost 0.15 x 0.10 and
    0.30 x 0.02 m (docs/decisions.md)."""
    tol = problem.gait.hip_tolerance
    enforce = problem.limits == "enforce"
    out: list[Attempt] = []
    for i, q in enumerate(STRADDLE_KNEES):
        out.append(Attempt(q, tol))
        if enforce and tol > SHORT_TOLERANCE:
            out.append(Attempt(q, SHORT_TOLERANCE))
        if i == 0 and enforce and problem.timing_free:
            own = problem.gait.times.over_single
            out += [Attempt(q, tol, t) for t in CROSSING_TIMES if not math.isclose(t, own)]
    return out
