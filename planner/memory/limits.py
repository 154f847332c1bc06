"""The limit a refusal names, in a word: what the envelope says stops a refused cell.

A refusal's detail is a sentence (planner.chain.feasibility for the straddle,
planner.checks for a plan's checks, planner.optimisation.second_stage for the second
stage, whose detail leads with the check its last motion broke). :func:`limit_of` names
the first of :data:`LIMITS` that the sentence names, the earliest in the text: the lead
reason, not the chain's reason quoted after it.
"""

from __future__ import annotations

# (the limit, phrases that name it), in no particular order: the earliest phrase wins.
LIMITS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("hip height", ("too high for the leg length",)),
    ("leg span", ("too large for the leg length",)),
    ("straddle", ("too large for the straddle",)),
    ("distance", ("obstacle too close",)),
    ("swing posture", ("no collision-free intermediate posture",)),
    ("clearance", ("safety boundary (first contact", "enter the safety boundary")),
    ("reach", ("cannot follow", "cannot reach", "out of reach", "its reach rows")),
    ("joint range", ("would leave its range", "range rows", "past its range")),
    ("joint speed", ("its speed limit", "speed rows")),
    ("joint torque", ("its torque limit", "torque rows")),
    ("knee q_min", ("stretch beyond q_min",)),
    ("floor", ("under the floor", "floor rows")),
    ("zmp", ("the zmp would leave", "zmp rows")),
    ("frontal", ("cross in the frontal plane", "overlap in plan view", "slide", "sideways")),
)


def limit_of(detail: str) -> str:
    """The limit the refusal ``detail`` names first ("other" where none is named)."""
    text = detail.lower()
    best: tuple[int, str] | None = None
    for name, phrases in LIMITS:
        for phrase in phrases:
            at = text.find(phrase)
            if at >= 0 and (best is None or at < best[0]):
                best = (at, name)
    return "other" if best is None else best[1]
