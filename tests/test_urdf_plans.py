"""Plans for robots reduced from a URDF (planner.robot.urdf): Talos (example-robot-data) steps over
0.10 x 0.05 m at 1.0 m with 3 cm margins with every property of every plan
(tests/test_pipeline.py CHECKS) and within its own URDF joint ranges; the hip range enforced
too. Its speed limits (URDF <limit velocity>) are checked against the chain's joint rates:
the knee's is exceeded by the chain alone (a strict xfail with the measured numbers), and
the default request's second stage makes the plan keep every limit."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from test_executable import assert_executable
from test_pipeline import CHECKS

import planner
import planner.errors
from planner.robot.builtin import get_builtin
from planner.robot.model import robot_to_dict

TALOS_CASE = {
    "obstacle": {"height": 0.10, "width": 0.05, "distance": 1.0},
    "limits": "report",  # the paper's chain on Talos (its knee speed: see below)
    "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
    "robot": "talos",
    "plane": "sagittal",  # Talos' recorded figures are the sagittal plane's
}


@cache
def talos_plan(enforce_hip_range: bool) -> dict:
    return planner.plan({**TALOS_CASE, "enforce_hip_range": enforce_hip_range}).document()


@pytest.mark.parametrize("enforce_hip_range", [False, True])
@pytest.mark.parametrize("prop", list(CHECKS))
def test_talos_steps_over_with_every_property(enforce_hip_range, prop) -> None:
    doc = talos_plan(enforce_hip_range)
    assert doc["robot"] == robot_to_dict(get_builtin("talos"))
    CHECKS[prop](doc, TALOS_CASE)


def test_talos_plan_within_its_urdf_ranges() -> None:
    doc = talos_plan(False)
    tr, lim = doc["trajectory"]["joints"], get_builtin("talos").joint_limits
    for side in ("left", "right"):
        for j in ("hip", "knee", "ankle"):
            v = np.asarray(tr[f"{side}_{j}"])
            lo, hi = getattr(lim, j)
            assert lo - 1e-6 <= v.min() and v.max() <= hi + 1e-6, (side, j)
    assert doc["diagnostics"]["joint_limit_excess"] == {"hip": 0.0, "knee": 0.0, "ankle": 0.0}
    assert doc["diagnostics"]["min_clearance"] >= 0.03 - 1e-6


def _max_speeds(doc: dict) -> dict[str, float]:
    """Largest joint rate per joint kind, by central differences of the sampled joints."""
    tr, T = doc["trajectory"]["joints"], doc["request"]["sample_time"]
    return {
        j: max(
            float(np.abs(np.gradient(np.asarray(tr[f"{s}_{j}"]), T)).max())
            for s in ("left", "right")
        )
        for j in ("hip", "knee", "ankle")
    }


def test_talos_joint_rates_are_real_and_hip_ankle_within_limits() -> None:
    """The plan's joint rates (central differences of the sampled joints) against Talos'
    URDF <limit velocity> 5.8 / 7.0 / 5.8 rad/s: hip and ankle within (measured 3.6, 5.0)."""
    doc = talos_plan(False)
    caps = get_builtin("talos").speed_limits
    speeds = _max_speeds(doc)
    assert speeds["hip"] <= caps.hip and speeds["ankle"] <= caps.ankle, speeds
    assert speeds["knee"] > 0.5 * caps.knee  # a real motion, not a trivially slow one


@pytest.mark.xfail(
    strict=True,
    reason="the paper's chain alone (limits: report): the trailing (left) knee flexes at "
    "8.6 rad/s at t = 10.83 s, 0.7 s into its 2 s crossing swing, past Talos' 7.0 rad/s; the "
    "default request's second stage keeps it (test below)",
)
def test_talos_knee_within_its_urdf_speed_limit() -> None:
    doc = talos_plan(False)
    assert _max_speeds(doc)["knee"] <= get_builtin("talos").speed_limits.knee


def test_talos_default_plan_keeps_every_limit() -> None:
    """The default request (limits: enforce): the chain's plan breaks the knee's speed, and
    the second stage, on Talos' own solver (built on first use, about 11 s), makes it
    keep every URDF range, speed and torque limit at every sample (measured: from the low
    swings in 5 Ipopt iterations, peak speed 0.45 of a limit, peak torque 0.68)."""
    req = {k: v for k, v in TALOS_CASE.items() if k != "limits"}
    doc = planner.plan(req).document()
    assert doc["diagnostics"]["stage"] == "optimised"
    assert doc["second_stage"]["warm_start"] == "low"
    assert "knee" in doc["second_stage"]["chain_refusal"]
    assert_executable(doc, req)


def test_talos_steps_over_a_refused_obstacle_with_faster_crossing_steps() -> None:
    """0.20 x 0.20 m: at the request's crossing timing (2.0 s single supports) every
    straddle's second stage is refused (an ankle out of reach); the request leaves that
    timing unset, so the planner tries the crossing steps at 1.2 s
    (planner.problem.CROSSING_TIMES), on the request's straddle: executable from the low
    swings (measured: 12 Ipopt iterations, about 21 s in all, 19 of them the refusals at
    2.0 s). The plan says which timing it used; the footholds keep it."""
    req = {**{k: v for k, v in TALOS_CASE.items() if k != "limits"}}
    req["obstacle"] = {"height": 0.20, "width": 0.20, "distance": 1.0}
    doc = planner.plan(req).document()
    assert doc["diagnostics"]["stage"] == "optimised"
    assert doc["step_over"]["over_single"] == 1.2
    assert doc["request"]["gait"]["step_times"]["over_single"] == 2.0  # the caller's echo
    refused = doc["diagnostics"]["straddles_refused"]
    assert {"knee_min_deg": 45.0, "hip_tolerance": 0.02} in refused
    assert {"knee_min_deg": 45.0, "hip_tolerance": 0.0} in refused
    crossing = [
        f for f in doc["footholds"] if f["kind"] in ("before", "first_over", "second_over", "after")
    ]
    assert len(crossing) == 4
    for f in crossing:
        assert f["touch_down"] - f["lift_off"] == pytest.approx(1.2, abs=1e-9)
    assert_executable(doc, req)


def test_talos_plan_as_csv_and_picture() -> None:
    from app.render import to_csv
    from planner.answer.figures import render

    doc = talos_plan(False)
    png = render(doc, "png")
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    csv = to_csv(doc).decode()
    lines = csv.strip().splitlines()
    assert len(lines) == len(doc["trajectory"]["t"]) + 1


def test_talos_refinement_solves() -> None:
    """The refinement (the second stage's problem on the returned plan) with Talos'
    outlines and masses: solved, and the refined plan keeps every URDF limit."""
    plan = planner.plan({**TALOS_CASE, "refine": {"enabled": True, "max_wall_time": 20.0}})
    r = plan.refinement
    assert r["status"] == "solved" and r["returned"] == "refined plan", r
    d = plan.document()["diagnostics"]
    assert not any(d["joint_limit_excess"].values())
    assert max(p["speed_ratio"] for p in d["joint_peaks"].values()) <= 1.0
    assert max(p["torque_ratio"] for p in d["joint_peaks"].values()) <= 1.0


def test_warmup_builds_talos_second_stage_solvers_when_asked() -> None:
    """STEPOVER_WARM_ROBOTS=talos: warm-up builds Talos' second-stage solvers for the
    default crossing timing and the faster one (a cold worker's first Talos 0.20 x 0.20 m
    had taken 30 s: a 504), so that a request then builds neither."""
    from dataclasses import replace

    import planner.api as api
    from planner.chain.delta import check_feasibility
    from planner.chain.footholds import gait_for
    from planner.optimisation.grid import ExecOptions
    from planner.optimisation.nlp import formulation_for
    from planner.problem import CROSSING_TIMES

    api.warmup(robots=("talos",))
    req = api.parse_request(
        {"obstacle": {"height": 0.2, "width": 0.2, "distance": 1.0}, "robot": "talos"}
    )
    problem = api._problem(req)
    for over in (problem.gait.times.over_single, *CROSSING_TIMES):
        times = replace(problem.gait.times, over_single=over)
        p = replace(problem, gait=replace(problem.gait, times=times))
        _, built = formulation_for(gait_for(p, check_feasibility(p)), p.sample_time, ExecOptions())
        assert not built, over


# Talos' 7 x 5 grid (bench/grid.py --robot talos: 1.0 m ahead, 3 cm margins) as the code
# before issue 26 planned it (its own solvers per robot and timing), recorded on
# 2026-12-25: the stage, the second stage's iterations, rounds and start, the crossing
# timing where the planner chose one, the swing soles' apex over the boundary (m); or the
# refusal's first words. The three whose second stages take 12-20 s (0.15 x 0.30,
# 0.20 x 0.20, 0.30 x 0.10 m; the second is test_talos_steps_over_a_refused_obstacle_...)
# are left out to keep the suite short and off its deadlines.
TALOS_GRID = {
    (0.02, 0.02): "analytic, apex 0.09",
    (0.02, 0.05): "analytic, apex 0.09",
    (0.02, 0.10): "analytic, apex 0.09",
    (0.02, 0.20): "optimised 8 it 1 rounds low, apex 0.12",
    (0.02, 0.30): "optimised 9 it 1 rounds low, apex 0.13",
    (0.05, 0.02): "analytic, apex 0.12",
    (0.05, 0.05): "analytic, apex 0.12",
    (0.05, 0.10): "analytic, apex 0.12",
    (0.05, 0.20): "analytic, apex 0.12",
    (0.05, 0.30): "optimised 8 it 1 rounds low, apex 0.12",
    (0.10, 0.02): "analytic, apex 0.12",
    (0.10, 0.05): "optimised 5 it 1 rounds low, apex 0.10",
    (0.10, 0.10): "analytic, apex 0.12",
    (0.10, 0.20): "analytic, apex 0.18",
    (0.10, 0.30): "optimised 11 it 1 rounds low, apex 0.10",
    (0.15, 0.02): "analytic, apex 0.16",
    (0.15, 0.05): "analytic, apex 0.15",
    (0.15, 0.10): "analytic, apex 0.15",
    (0.15, 0.20): "optimised 12 it 1 rounds low, apex 0.12",
    (0.20, 0.02): "analytic, apex 0.16",
    (0.20, 0.05): "analytic, apex 0.17",
    (0.20, 0.10): "optimised 9 it 1 rounds low, apex 0.09",
    (0.20, 0.30): "refused: obstacle too large for the straddle: with the hip at most 0.",
    (0.25, 0.02): "analytic, apex 0.16",
    (0.25, 0.05): "optimised 9 it 1 rounds low, apex 0.08",
    (0.25, 0.10): "optimised 15 it 2 rounds low, apex 0.07",
    (0.25, 0.20): "refused: obstacle too large for the straddle: with the hip at most 0.",
    (0.25, 0.30): "refused: obstacle too large for the straddle: with the hip at most 0.",
    (0.30, 0.02): "optimised 14 it 2 rounds low, apex 0.07",
    (0.30, 0.05): "optimised 10 it 1 rounds low, apex 0.07",
    (0.30, 0.20): "refused: obstacle too large for the straddle: with the hip at most 0.",
    (0.30, 0.30): "refused: obstacle too large for the straddle: with the hip at most 0.",
}


def _grid_line(h: float, w: float) -> str:
    req = {
        "obstacle": {"height": h, "width": w, "distance": 1.0},
        "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
        "robot": "talos",
        "plane": "sagittal",
    }
    try:
        doc = planner.plan(req).document()
    except planner.errors.Problem as exc:
        return f"refused: {exc.detail[:60]}"
    s, line = doc["second_stage"], doc["diagnostics"]["stage"]
    if s["status"] != "not_needed":
        line += f" {s['iterations']} it {s['rounds']} rounds {s['warm_start']}"
    if doc["step_over"]["over_single"] != doc["request"]["gait"]["step_times"]["over_single"]:
        line += f" at {doc['step_over']['over_single']:g} s"
    apex = max(doc["diagnostics"]["swing_sole_apex"].values(), default=0.0)
    return f"{line}, apex {apex:.2f}"


def test_talos_grid_is_planned_as_before_one_nlp_for_every_robot() -> None:
    """Issue 26: Talos now plans on the NLPs HRP-2's warm-up built (the robot's numbers are
    parameters); its grid comes out line for line as it did on solvers of its own, and
    every plan returned passed every check (planner.checks.verify, run on each)."""
    got = {hw: _grid_line(*hw) for hw in TALOS_GRID}
    assert got == TALOS_GRID
