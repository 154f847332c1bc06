"""Building a robot's atlas (issue 28): each node planned by the planner itself, the grid
swept serially or on Dask distributed, resumable and deterministic.

- :mod:`planner.sweep.node`: one node: the full plan, then its solve from the atlas start;
- :mod:`planner.sweep.build`: the grid, the directory of finished nodes, the atlas file;
- :mod:`planner.sweep.distributed`: the same sweep on a Dask cluster (the ``sweep`` extra).
"""
