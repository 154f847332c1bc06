"""Shared fixtures.

``browser``: a headless Chromium WebDriver (Selenium; see tests/browser.py), one per test
module.

``paper_plan``: the paper's chain alone on the paper's case (Verrelst et al. §III/Fig. 3:
a 0.20 m high, 0.05 m wide obstacle; 3 cm safety margins as in the 2006 planner; obstacle
1.0 m ahead; ``limits: report``, so the chain's own plan, whose hip leaves HRP-2's range),
computed once per test session. ``executable_plan``: the same request with the default
limits (enforce) in the sagittal plane alone; ``plan_3d``: the default request (3-D).

The numeric libraries run one thread each, as the service's workers do (app.worker) and
``.ci/run`` does, set here before numpy is first imported: with threaded BLAS one golden
case (0.15 x 0.10 m in 3-D) comes out different in its last bits, and takes another path.

Every test module ends with no planner worker of the test process left running: a pool that
outlives its test warms up for 25 s on both cores and took the CPU from the next server
(session 13's CI failure, docs/performance.md).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import pytest  # noqa: E402

PAPER_REQUEST = {
    "obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0},
    "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
}
PLAN_3D_REQUEST = {**PAPER_REQUEST, "plane": "3d"}  # the default request, said explicitly
# the paper's case made executable in the sagittal plane alone (research): the sagittal
# second stage's own figures (its torques are the planar model's inverse dynamics)
SAGITTAL_REQUEST = {**PAPER_REQUEST, "plane": "sagittal"}
# the paper's chain alone, as the paper plans it: in the sagittal plane
CHAIN_REQUEST = {**PAPER_REQUEST, "limits": "report", "plane": "sagittal"}


@pytest.fixture(scope="module", autouse=True)
def _no_stray_workers():
    from app.localserver import workers_left

    yield
    left = workers_left(os.getpid(), 5.0)  # a stopped pool's workers end within 0.05 s
    assert not left, f"planner workers of this process still running: {left}"


@pytest.fixture(scope="session")
def paper_plan():
    from plans import plan_of

    return plan_of(CHAIN_REQUEST)


@pytest.fixture(scope="session")
def executable_plan():
    """The sagittal second stage's plan of the paper's case (SAGITTAL_REQUEST); the
    default request's (3-D) is ``plan_3d``."""
    from plans import plan_of

    return plan_of(SAGITTAL_REQUEST)


@pytest.fixture(scope="session")
def plan_3d():
    """The paper's case in 3-D (plane: 3d): the lateral motion and its checks."""
    from plans import plan_of

    return plan_of(PLAN_3D_REQUEST)


@pytest.fixture(scope="session")
def document_3d(plan_3d):
    return plan_3d.document()


@pytest.fixture(scope="session")
def executable_document(executable_plan):
    return executable_plan.document()


@pytest.fixture(scope="session")
def paper_document(paper_plan):
    return paper_plan.document()


@pytest.fixture(scope="session")
def paper_crossing(paper_plan):
    """The crossing swings (B2-B3) replanned on the paper plan's final hip x and its hip
    height profile without ΔZ_h: (plan, base hip z, CrossingResult)."""
    from dataclasses import replace

    from planner.chain.crossing import plan_crossings
    from planner.chain.motion import hip_height_profile

    p = paper_plan
    base_z = hip_height_profile(p.problem.robot, p.gait, p.t, p.feasibility.hip_height)
    m = replace(p.final, hip_z=base_z)
    return p, base_z, plan_crossings(p.problem, p.gait, m, base_z, None)


@pytest.fixture(scope="module")
def browser():
    from browser import chrome

    with chrome() as driver:
        yield driver
