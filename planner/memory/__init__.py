"""A memory of motion (issue 28): the atlas of a robot's solved second-stage problems,
the warm starts interpolated from it, and the envelope it answers.

- :mod:`planner.memory.atlas`: the atlas, its file and its interpolated warm starts;
- :mod:`planner.memory.store`: where atlases are found (the package's, the cache's);
- :mod:`planner.memory.limits`: the limit a refusal names, in a word;
- :mod:`planner.memory.envelope`: what a robot steps over, answered from its atlas.

Building one runs the planner itself: :mod:`planner.sweep`, a layer above the pipeline.
"""
