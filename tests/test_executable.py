"""The second stage (planner.optimisation): the paper's case made executable by HRP-2.

The paper's chain alone plans the paper's case with the trailing hip 15.5 deg past HRP-2's
range and 2.2x its speed limit (tests/test_checks.py); by default the plan that comes back
keeps every joint range, speed and torque limit at every 5 ms sample, plus every property
of tests/test_pipeline.py (clearance, knees, floor, ZMP in the support region, flat and
still stance feet), checked here on the document itself, independently of the planner's
own checks.

In the sagittal plane alone (``plane: "sagittal"``): these are the sagittal second stage's
figures and machinery; the default request's plan in 3-D, which the same stage makes
executable with the 3-D legs' parts in its rows, is tests/test_frontal_checks.py's (and
the 3-D grid tests/test_properties.py's).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SAGITTAL_REQUEST as PAPER_REQUEST
from plans import plan_of
from test_pipeline import CHECKS

import planner
from planner.optimisation.grid import ExecOptions, nodes_for, spline_for
from planner.optimisation.window import WindowOptions, window_for
from planner.robot.dynamics import joint_torques

SIDES = ("left", "right")
JOINTS = ("hip", "knee", "ankle")


def assert_executable(doc: dict, request: dict) -> None:
    """Every joint within its range, speed and torque limit at every published sample
    (from the published angles and torques, independently of the planner's checks), and
    every property of a plan but two of the chain's own: the optimiser keeps the ZMP in
    the support region without tracking the reference (second_loop_5x), and it may move
    the straddle's hip beyond δ_DS's tolerance."""
    robot, tr = doc["robot"], doc["trajectory"]
    T = doc["request"]["sample_time"]
    for side in SIDES:
        for j in JOINTS:
            q = np.asarray(tr["joints"][f"{side}_{j}"])
            lo, hi = robot["joint_limits"][j]
            assert lo - 1e-6 <= q.min() and q.max() <= hi + 1e-6, (side, j)
            speed = np.abs(np.gradient(q, T)).max()
            assert speed <= robot["speed_limits"][j] * (1 + 1e-6), (side, j, speed)
            tau = np.abs(np.asarray(tr["joint_torques"][f"{side}_{j}"])).max()
            assert tau <= robot["torque_limits"][j] * (1 + 1e-6), (side, j, tau)
    peaks = doc["diagnostics"]["joint_peaks"]
    assert max(p["speed_ratio"] for p in peaks.values()) <= 1.0
    assert max(p["torque_ratio"] for p in peaks.values()) <= 1.0
    assert doc["diagnostics"]["joint_limit_excess"] == {"hip": 0.0, "knee": 0.0, "ankle": 0.0}
    for name, check in CHECKS.items():
        if name not in ("second_loop_5x", "straddle"):
            check(doc, request)


def test_the_paper_case_is_executable(executable_document) -> None:
    doc = executable_document
    assert doc["diagnostics"]["stage"] == "optimised"
    s = doc["second_stage"]
    # its wall-clock figures are among the timings too (ms), which ?timings=false leaves out
    t = doc["diagnostics"]["timings_ms"]
    assert t["second_stage_solve"] == pytest.approx(1000 * s["solve_time"], abs=1e-3)
    assert t["second_stage_build"] == pytest.approx(1000 * s["build_time"], abs=1e-3)
    assert s["status"] == "solved" and 5 <= s["iterations"] <= 150
    assert s["kinematic_first"] is False  # its chain reaches every foothold
    assert "left hip would leave its range" in s["chain_refusal"]
    assert_executable(doc, PAPER_REQUEST)
    tr = doc["trajectory"]
    so, kinds = doc["step_over"], {f.get("kind"): f for f in doc["footholds"]}
    t = np.asarray(tr["t"])
    m = (t >= kinds["first_over"]["touch_down"]) & (t <= kinds["second_over"]["lift_off"])
    for kind, x in (("first_over", so["front_ankle_x"]), ("second_over", so["rear_ankle_x"])):
        ax = np.asarray(tr[kinds[kind]["foot"]]["ankle"]["x"])[m]
        assert np.abs(ax - x).max() < 1e-6


def test_the_steps_before_and_after_keep_the_chains_swings(
    executable_document, paper_document
) -> None:
    # Only the crossing swings are reshaped. When the outer ones were free too, the
    # paper's 0.19 m step before the obstacle swung its ankle 0.52 m back and up to
    # 0.56 m, and the step after 0.51 m forward: counterweights, within every limit.
    ex, ch = executable_document["trajectory"], paper_document["trajectory"]
    np.testing.assert_array_equal(ex["t"], ch["t"])
    t = np.asarray(ex["t"])
    outer = [f for f in executable_document["footholds"] if f["kind"] in ("before", "after")]
    assert len(outer) == 2
    for f in outer:
        m = (t >= f["lift_off"]) & (t <= f["touch_down"])
        for c in ("x", "z"):
            a = np.asarray(ex[f["foot"]]["ankle"][c])[m]
            b = np.asarray(ch[f["foot"]]["ankle"][c])[m]
            # the same swing, up to the warm start's 20 ms low-pass filter
            assert np.abs(a - b).max() < 1e-3, (f["kind"], c)
        ax = np.asarray(ex[f["foot"]]["ankle"]["x"])[m]
        assert f["from_x"] - 1e-3 <= ax.min() and ax.max() <= f["x"] + 1e-3
        assert np.asarray(ex[f["foot"]]["ankle"]["z"])[m].max() < 0.16


def test_the_published_torques_are_the_inverse_dynamics_of_the_published_motion(
    executable_plan, executable_document
) -> None:
    p, tr = executable_plan, executable_document["trajectory"]
    m = p.final
    T = p.problem.sample_time
    tau = joint_torques(
        p.problem.robot, p.pose, m.left.x, m.right.x, m.left.support, m.right.support, T
    )
    for key, v in tau.items():
        np.testing.assert_allclose(tr["joint_torques"][key], v, atol=1e-6)


def test_the_swing_soles_apex_is_reported(executable_document) -> None:
    doc = executable_document
    apex = doc["diagnostics"]["swing_sole_apex"]
    top = 0.20 + 0.03
    for side in SIDES:
        f = doc["trajectory"][side]
        ax, az, pitch = (
            np.asarray(f["ankle"]["x"]),
            np.asarray(f["ankle"]["z"]),
            np.asarray(f["foot_pitch"]),
        )
        sw = ~np.asarray(f["support"])
        over = sw & (ax + 0.1356 > 1.0 - 0.03) & (ax - 0.105 < 1.05 + 0.03)
        # the outline's lowest point (a foot can turn past vertical over the obstacle)
        low = np.min(
            [
                az[over] + np.sin(pitch[over]) * px + np.cos(pitch[over]) * pz
                for px, pz in doc["robot"]["outlines"]["foot"]
            ],
            axis=0,
        )
        assert apex[side] == pytest.approx(low.max() - top, abs=1e-6)
        assert 0.0 < apex[side] < 0.6


@pytest.mark.parametrize("which", ["executable", "chain"])
def test_the_swings_overshoot_is_reported(which, executable_document, paper_document) -> None:
    # From the published ankle x and footholds: how far each crossing swing goes behind its
    # lift-off and ahead of its landing.
    doc = executable_document if which == "executable" else paper_document
    tr, t = doc["trajectory"], np.asarray(doc["trajectory"]["t"])
    got = doc["diagnostics"]["swing_overshoot"]
    crossing = [f for f in doc["footholds"] if f["kind"] in ("first_over", "second_over")]
    assert {f["foot"] for f in crossing} == set(got) == set(SIDES)
    for f in crossing:
        ax = np.asarray(tr[f["foot"]]["ankle"]["x"])[(t >= f["lift_off"]) & (t <= f["touch_down"])]
        assert got[f["foot"]]["behind"] == pytest.approx(max(0.0, f["from_x"] - ax.min()), abs=2e-6)
        assert got[f["foot"]]["ahead"] == pytest.approx(max(0.0, ax.max() - f["x"]), abs=2e-6)
    if which == "chain":  # the trailing foot ends a little past its landing (7.7 cm)
        assert 0.05 < got["left"]["ahead"] < 0.1
    else:  # from the low swings 11 cm past it (0.53 m, and back, from the chain's motion)
        assert 0.05 < got["left"]["ahead"] < 0.15


@pytest.mark.parametrize(("height", "width"), [(0.20, 0.05), (0.20, 0.02)])
def test_low_swings_on_request_give_a_motion_an_engineer_would_draw(
    height: float, width: float
) -> None:
    # swings: low starts the second stage from plain low swings and stops only once the
    # cost has settled: the paper's case then comes back with the soles 1-3 cm above the
    # safety boundary (5-7 cm when stopped once met, the default; 35 / 41 cm from the
    # chain's motion), the ankles well below the hip (the nearest, 0.195 m, is the
    # trailing foot folded up under the straddle's low hip just after lift-off; from the
    # chain's motion they rise 0.78 m above it), no foot more than 12 cm past its lift-off
    # or landing (0.53 m from the chain's) and the trunk within 12 deg of upright (-31 to
    # +23 deg from the chain's). 0.20 x 0.02 m too.
    req = {**_request(height, width), "swings": "low"}
    doc = planner.plan(req).document()
    assert doc["request"]["swings"] == "low"
    assert doc["second_stage"]["warm_start"] == "low"
    assert doc["second_stage"]["iterations"] > 20
    assert_executable(doc, req)
    d, tr = doc["diagnostics"], doc["trajectory"]
    assert max(d["swing_sole_apex"].values()) < 0.05
    assert max(max(v.values()) for v in d["swing_overshoot"].values()) < 0.12
    hip_z = np.asarray(tr["hip"]["z"])
    for side in SIDES:
        assert (np.asarray(tr[side]["ankle"]["z"]) < hip_z - 0.15).all()
    assert np.degrees(np.abs(np.asarray(tr["trunk_pitch"]))).max() < 12.0


def test_the_default_start_is_from_low_swings_stopped_once_met(executable_document) -> None:
    # The default (swings: auto) starts the paper's case from the low swings and stops
    # MET_ITERATIONS after its rows are met: 10 iterations (24 until the cost settles),
    # the soles 5 / 7 cm over the boundary (2 / 1 cm settled; 35 / 41 cm from the chain's
    # motion).
    s = executable_document["second_stage"]
    assert s["warm_start"] == "low" and s["status"] == "solved" and s["iterations"] < 16
    assert max(executable_document["diagnostics"]["swing_sole_apex"].values()) < 0.10


def test_swings_chain_starts_from_the_chains_motion_with_its_high_feet() -> None:
    # The paper's chain's swings kept: 9 iterations, the soles 0.35-0.41 m over.
    req = {**PAPER_REQUEST, "swings": "chain"}
    doc = planner.plan(req).document()
    s = doc["second_stage"]
    assert doc["request"]["swings"] == "chain"
    assert s["warm_start"] == "chain" and s["iterations"] < 16
    assert max(doc["diagnostics"]["swing_sole_apex"].values()) > 0.3
    assert_executable(doc, req)


def test_limits_report_keeps_the_chains_plan(paper_document) -> None:
    assert paper_document["diagnostics"]["stage"] == "analytic"
    assert paper_document["second_stage"] == {"status": "not_needed"}


def test_legacy_enforce_hip_range_is_accepted() -> None:
    # the hip range is always kept now; the field still parses (and holds the chain to it)
    req = planner.api.parse_request({**PAPER_REQUEST, "enforce_hip_range": True})
    assert req.enforce_hip_range is True and req.limits == "enforce"


def test_nodes_cover_the_window_and_the_double_supports_densely() -> None:
    import planner.api as api
    from planner.chain.delta import check_feasibility
    from planner.chain.footholds import gait_for

    problem = api._problem(api.parse_request(PAPER_REQUEST))
    gait = gait_for(problem, check_feasibility(problem))
    window = window_for(gait, WindowOptions())
    opts = ExecOptions()
    nodes = nodes_for(window, 0.005, opts)
    t = nodes.limit * 0.005
    for p in window.phases:
        if p.swing is None:  # every sample of a double support is a node
            k = np.arange(round(p.start / 0.005), round(p.end / 0.005) + 1)
            assert np.isin(k, nodes.limit).all()
    assert np.diff(t).max() <= opts.zmp_spacing + 1e-9
    assert np.diff(nodes.clear).max() * 0.005 <= opts.clear_spacing + 1e-9
    spl = spline_for(window, opts)
    # the correction vanishes with three derivatives at both ends of the window
    B = spl.basis(np.array([0.0, window.duration]))
    assert np.abs(B[:, 4:-4]).max() < 1e-12


def _request(height: float, width: float, **extra) -> dict:
    return {
        "obstacle": {"height": height, "width": width, "distance": 1.0},
        "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
        "plane": "sagittal",
        **extra,
    }


def _same_motion(a: dict, b: dict) -> bool:
    ta, tb = a["trajectory"], b["trajectory"]
    return all(
        np.array_equal(np.asarray(ta[k][c]), np.asarray(tb[k][c]))
        for k, cs in (("hip", ("x", "z")), ("joints", tuple(ta["joints"])))
        for c in cs
    )


def test_a_plan_depends_on_its_request_only(executable_document) -> None:
    # One built solver serves every request of a worker: the paper's case after another
    # optimised obstacle (another window in time, two rounds) comes back bit for bit.
    # The rounds after the first start warm (the previous solve's multipliers, a second
    # solver): 0.05 x 0.30 m (two rounds, on the short straddle) twice gives the same bits.
    other = planner.plan(_request(0.05, 0.30))
    assert other.diagnostics["stage"] == "optimised" and other.second["rounds"] >= 2
    again = planner.plan(PAPER_REQUEST).document()
    assert _same_motion(again, executable_document)
    assert _same_motion(planner.plan(_request(0.05, 0.30)).document(), other.document())


@pytest.mark.parametrize("swings", ["chain", "auto"])
def test_the_second_stage_works_on_the_requests_own_window(swings: str) -> None:
    # 0.02 x 0.20 m: its window starts 1.6 s later than the paper's case, whose gait built
    # the cached solver (same phase structure). The motion changes inside its own window
    # only. Outside it, from the chain's motion, it is the chain's; from the low swings
    # (the default) the feet, hip height and trunk are the chain's and the hip x is the
    # second loop's on the low swings' own ZMP (0.6 mm from the chain's here).
    import planner.api as api
    from planner.chain.delta import check_feasibility
    from planner.chain.footholds import gait_for

    req = {**_request(0.02, 0.20), "swings": swings}
    problem = api._problem(api.parse_request(req))
    w = window_for(gait_for(problem, check_feasibility(problem)), WindowOptions())
    paper = api._problem(api.parse_request(PAPER_REQUEST))
    w_paper = window_for(gait_for(paper, check_feasibility(paper)), WindowOptions())
    assert w.structure() == w_paper.structure() and w.t0 > w_paper.t0 + 1.0
    chain = planner.plan({**req, "limits": "report"}).document()["trajectory"]
    doc = planner.plan(req).document()
    assert doc["diagnostics"]["stage"] == "optimised"
    assert doc["second_stage"]["warm_start"] == ("chain" if swings == "chain" else "low")
    tr = doc["trajectory"]
    t = np.asarray(tr["t"])
    outside = (t < w.t0 - 1e-9) | (t > w.t1 + 1e-9)
    moved = np.abs(np.asarray(tr["hip"]["x"]) - np.asarray(chain["hip"]["x"])) > 1e-9
    assert moved[~outside].any()
    for side in SIDES:
        for c in ("x", "z"):
            got = np.asarray(tr[side]["ankle"][c])[outside]
            np.testing.assert_array_equal(got, np.asarray(chain[side]["ankle"][c])[outside])
    np.testing.assert_array_equal(
        np.asarray(tr["hip"]["z"])[outside], np.asarray(chain["hip"]["z"])[outside]
    )
    if swings == "chain":
        assert not moved[outside].any()
    else:
        assert 0.0 < np.abs(np.asarray(tr["hip"]["x"]) - chain["hip"]["x"])[outside].max() < 0.005
    # Outside the window the ZMP tracks its reference as closely as the chain's (1.6 mm
    # from the low swings, 2.7 mm from the chain's; 19 mm with the first loop's hip only).
    zmp_error = np.abs(np.asarray(tr["zmp"]) - np.asarray(tr["zmp_ref"]))[outside]
    assert zmp_error.max() < 0.004
    assert_executable(doc, req)


# The 7 x 5 grid (heights x widths 0.02-0.30 m, 1.0 m away, 3 cm margins): obstacles the
# chain alone does not make executable, each made so by the second stage (the paper's
# case is tested above), with where it started, whether its first solve was a kinematic
# one, and the straddle (knee bend, hip tolerance). The low swings go first, on the
# chain's hip height, with LOW_FIRST_ITERATIONS (40) of their own, each solve stopped
# MET_ITERATIONS after it meets its rows: they make every one executable, in 8-39
# iterations, the soles 5.5-14 cm over the safety boundary (0.30 x 0.02 and 0.30 x 0.05 m:
# 23 and 25; from the chain's motion before, 108 each, 12-23 s; 0.05 x 0.30 m: 19 on the
# short straddle). 0.10 x 0.20 m has no chain motion (no P1/P2) on the request's 45 deg
# straddle, and only the low swings on its 25 deg one. Iteration counts decide them all,
# not the machine's speed, at the default budget.
GRID_OPTIMISED = {
    (0.02, 0.20): ("low", False, 45.0, 0.02),
    (0.02, 0.30): ("low", False, 45.0, 0.02),
    (0.05, 0.20): ("low", False, 45.0, 0.02),
    (0.05, 0.30): ("low", True, 45.0, 0.0),
    (0.10, 0.20): ("low", True, 25.0, 0.02),
    (0.15, 0.02): ("low", False, 45.0, 0.02),
    (0.15, 0.05): ("low", False, 45.0, 0.02),
    (0.15, 0.10): ("low", False, 45.0, 0.02),
    (0.20, 0.02): ("low", False, 45.0, 0.02),
    (0.20, 0.10): ("low", False, 45.0, 0.02),
    (0.25, 0.02): ("low", False, 45.0, 0.02),
    (0.25, 0.05): ("low", False, 45.0, 0.02),
    (0.25, 0.10): ("low", False, 45.0, 0.02),
    (0.30, 0.02): ("low", False, 45.0, 0.02),
    (0.30, 0.05): ("low", False, 45.0, 0.02),
}


@pytest.mark.parametrize(("height", "width"), sorted(GRID_OPTIMISED))
def test_grid_obstacles_are_made_executable(height: float, width: float) -> None:
    req = _request(height, width)
    doc = plan_of(req).document()  # shared with tests/test_golden.py
    assert doc["diagnostics"]["stage"] == "optimised"
    assert doc["second_stage"]["status"] in ("solved", "max_iter", "max_time")
    d = doc["diagnostics"]
    start, kinematic, knee, tolerance = GRID_OPTIMISED[(height, width)]
    assert d["straddle_hip_tolerance"] == tolerance
    # the document's straddle says how it was sized (the request echo keeps the caller's)
    assert doc["step_over"]["hip_tolerance"] == d["straddle_hip_tolerance"]
    assert doc["request"]["gait"]["hip_tolerance"] == 0.02
    assert doc["second_stage"]["warm_start"] == start
    assert doc["second_stage"]["kinematic_first"] is kinematic
    assert d["straddle_knee_min_deg"] == knee
    if (height, width) == (0.10, 0.20):
        assert "(P1/P2, §IV.B)" in doc["second_stage"]["chain_refusal"]
    if start == "low":
        assert max(d["swing_sole_apex"].values()) < 0.15
    assert_executable(doc, req)


def test_when_the_second_stage_fails_the_refusal_names_the_limit(monkeypatch) -> None:
    # An optimisation that gives back the chain's own motion (as if Ipopt had stopped at
    # once): the plan is refused by the checks, naming the joint, the limit, the time and
    # by how much, with the chain's refusal and the second stage's report.
    import planner.optimisation.solve as ex
    from planner.errors import Problem as ProblemError

    def no_progress(problem, gait, motion, *_args):  # make_executable's arguments
        return ex.Outcome(motion, "max_iter", 200, 1.0, 0.0, 1, {}, (10, 10))

    monkeypatch.setattr(ex, "make_executable", no_progress)
    with pytest.raises(ProblemError) as err:
        planner.plan(PAPER_REQUEST)
    e = err.value
    assert e.slug == "obstacle-infeasible"
    assert "the left hip would leave its range [-125, 42] deg" in e.detail
    assert "15.5 deg past the limit" in e.detail
    assert "ended max_iter after 200 iterations" in e.detail
    info = e.extra["second_stage"]
    assert info["status"] == "max_iter" and info["iterations"] == 200
    assert "left hip would leave its range" in info["chain_refusal"]


def test_a_diverged_last_solve_falls_back_to_the_last_round_that_met_its_rows(
    monkeypatch,
) -> None:
    # A last solve that diverged (here: the hip 0.5 m up, no leg reaches the floor) is
    # checked first, then the earlier round's motion (here: the chain's own), whose
    # refusal is the one that says something.
    from dataclasses import replace

    import planner.optimisation.solve as ex
    from planner.errors import Problem as ProblemError

    fallback = [True]

    def diverged(problem, gait, motion, *_args):  # make_executable's arguments
        junk = replace(motion, hip_z=motion.hip_z + 0.5)
        earlier = motion if fallback[0] else None
        return ex.Outcome(junk, "max_time", 300, 1.0, 0.0, 3, {}, (10, 10), False, earlier)

    monkeypatch.setattr(ex, "make_executable", diverged)
    with pytest.raises(ProblemError) as err:
        planner.plan(PAPER_REQUEST)
    assert err.value.detail.startswith("the left hip would leave its range [-125, 42] deg")
    fallback[0] = False
    with pytest.raises(ProblemError) as err:
        planner.plan(PAPER_REQUEST)
    assert err.value.detail.startswith("a leg cannot follow the optimised motion")


def _refused_after(
    monkeypatch, status: str, iterations: int, rounds: int, viol: dict, kinematic: bool = False
):
    """The paper's case refused after a mocked second stage whose motion is junk (the hip
    0.5 m up: no leg reaches the floor) with this outcome, no fallback."""
    from dataclasses import replace

    import planner.optimisation.solve as ex
    from planner.errors import Problem as ProblemError

    def outcome(problem, gait, motion, *_args):  # make_executable's arguments
        junk = replace(motion, hip_z=motion.hip_z + 0.5)
        return ex.Outcome(junk, status, iterations, 1.0, 0.0, rounds, viol, (10, 10), kinematic)

    monkeypatch.setattr(ex, "make_executable", outcome)
    with pytest.raises(ProblemError) as err:
        planner.plan(PAPER_REQUEST)
    return err.value


def test_a_last_solve_far_from_its_rows_is_refused_with_the_chains_refusal(
    monkeypatch,
) -> None:
    # A last solve that ended far from its rows (here: ZMP rows out by 0.5 m) with no round
    # that met them: its iterate is no motion to judge (HRP-2's 0.30 x 0.10 m with 0.1 s
    # double supports had said "the ZMP would leave the support region by 61.121 m"). The
    # refusal is the chain's (the joint, the limit, the time, by how much) and the rows the
    # optimisation could not meet. Near its rows (1e-3), the motion's own check stands.
    viol = {"zmp": 0.5, "clearance": 0.0, "lift": 0.0}
    d = _refused_after(monkeypatch, "stalled", 90, 2, viol).detail
    assert d.startswith("the left hip would leave its range [-125, 42] deg")
    assert "last solve ended stalled after 90 iterations: its zmp rows violated by up to 0.5 m" in d
    d = _refused_after(monkeypatch, "stalled", 90, 2, {**viol, "zmp": 1e-3}).detail
    assert d.startswith("a leg cannot follow the optimised motion")


def test_a_diverged_warm_round_is_solved_again_cold(monkeypatch) -> None:
    # 0.15 x 0.10 m takes two rounds, the second warm (the first's multipliers). Made to
    # diverge, that round is solved once more from the same start, cold, and the motion
    # meets every row. (On 0.02 x 0.30 m a warm fourth round stalled 0.64 m out after a
    # floor bound was tightened between nodes; cold from the same start it met them.)
    from planner.optimisation.nlp import formulation_for
    from planner.optimisation.solve import ROW_TOL, make_executable

    p = planner.plan(_request(0.15, 0.10, limits="report"))
    form, _ = formulation_for(p.gait, p.problem.sample_time, ExecOptions())
    real, calls = form.warm_solver, []

    class DivergedOnce:
        def __call__(self, **kw):
            calls.append(kw)
            if len(calls) > 1:
                return real(**kw)
            x = np.asarray(kw["x0"]).reshape(-1)
            return {"x": x + 0.3, "g": np.full(form.n_g, 1e3), "lam_g": 0, "lam_x": 0}

        def stats(self):
            return real.stats() if len(calls) > 1 else {"iter_count": 7, "return_status": "x"}

    monkeypatch.setattr(form, "warm_solver", DivergedOnce())
    out = make_executable(p.problem, p.gait, p.final)
    assert "lam_g0" in calls[0]  # the warm round that diverged
    assert out.status == "solved" and out.rounds >= 3
    assert max(out.violations.values()) <= ROW_TOL


def test_a_failed_kinematic_solve_is_refused_with_the_chains_reason(monkeypatch) -> None:
    # Only the kinematic first solve ran and it did not meet its rows: its iterate (ZMP
    # and torques left free) is not judged; the refusal is the chain's, with the rows the
    # optimisation could not meet.
    viol = {"reach": 0.0042, "zmp": 0.0, "lift": 0.01}
    err = _refused_after(monkeypatch, "infeasible", 39, 1, viol, kinematic=True)
    d = err.detail
    assert d.startswith("the left hip would leave its range [-125, 42] deg")
    assert "kinematic first solve ended infeasible after 39 iterations" in d
    assert "its reach rows violated by up to 0.0042 m²" in d
    assert err.extra["second_stage"]["kinematic_first"] is True
    # solved, but no time was left for the whole problem (ZMP left free: not judged)
    d = _refused_after(monkeypatch, "solved", 60, 1, {"zmp": 0.0}, kinematic=True).detail
    assert d.startswith("the left hip would leave its range")
    assert "no time or iterations were left for the whole problem" in d


def test_neighbour_nodes_of_a_breach() -> None:
    from planner.optimisation.solve import _neighbours

    nodes = np.array([2, 10, 18, 19, 20, 28])
    assert _neighbours(nodes, np.array([14])).tolist() == [1, 2]
    assert _neighbours(nodes, np.array([0, 30])).tolist() == [0, 5]
    assert _neighbours(nodes, np.array([19])).tolist() == [2, 3]
    assert _neighbours(nodes, np.array([], dtype=int)).size == 0


def test_clearance_extras_reach_a_standing_legs_thigh_and_shank_not_its_foot() -> None:
    import planner.api as api
    from planner.chain.delta import check_feasibility
    from planner.chain.footholds import gait_for
    from planner.optimisation.nlp import Formulation
    from planner.optimisation.rows import N_POINTS
    from planner.optimisation.solve import _Watch

    problem = api._problem(api.parse_request(PAPER_REQUEST))
    window = window_for(gait_for(problem, check_feasibility(problem)), WindowOptions())
    form = Formulation.__new__(Formulation)  # only window, T and the nodes are read
    form.window, form.T = window, 0.005
    form.nodes = nodes_for(window, 0.005, ExecOptions())
    kc = form.nodes.clear
    ph = window.phases[2]  # the first crossing swing: leg 0 swings, leg 1 stands
    i = int(np.flatnonzero(np.abs(kc * 0.005 - 0.5 * (ph.start + ph.end)) < 0.011)[0])
    watch = _Watch.__new__(_Watch)
    watch.form, watch.clear_extra = form, np.zeros(kc.size)
    watch.clear_extra[i] = 0.003
    rows = watch.clear_rows().reshape(kc.size, N_POINTS)
    # per leg: thigh (1 point), shank (2), foot (2)
    assert rows[i].tolist() == [0.003] * 5 + [0.003] * 3 + [0.0, 0.0]
    assert not np.delete(rows, i, axis=0).any()


def test_tightening_never_crosses_a_rows_bounds() -> None:
    # A joint 2.2x its speed limit between nodes once tightened the nodes' upper bound
    # below their lower one, and Ipopt raised on the ill-posed problem (a 500, not a
    # refusal). Whatever the excess, each bound moves at most CROSS_CAP of the row's width.
    import planner.api as api
    from planner.chain.delta import check_feasibility
    from planner.chain.footholds import gait_for
    from planner.optimisation.nlp import formulation_for, limit_bounds
    from planner.optimisation.solve import CROSS_CAP, _Watch

    problem = api._problem(api.parse_request(PAPER_REQUEST))
    gait = gait_for(problem, check_feasibility(problem))
    form, _ = formulation_for(gait, 0.005, ExecOptions())
    labels = form.block("limit").labels
    kl = form.nodes.limit
    watch = _Watch.__new__(_Watch)
    watch.form, watch.samples = form, np.arange(2, kl.max() + 2)
    watch.robot = problem.robot
    watch.lo_extra = np.zeros((len(labels), kl.size))
    watch.hi_extra = np.zeros((len(labels), kl.size))
    watch.floor_extra = np.zeros(form.nodes.floor.size)
    watch.swing = np.zeros((2, watch.samples.size), dtype=bool)
    speed = np.asarray(labels) == "joint speed"
    over = np.where(speed[:, None], 1.3, -1.0) * np.ones((1, watch.samples.size))
    watch.excess = lambda y: (-np.ones_like(over), over)  # type: ignore[method-assign]
    assert not watch.tighten(np.zeros((watch.samples.max() + 2, 9)))
    lo, hi = limit_bounds(problem.robot, form.opts, labels)
    new_hi = hi[:, None] - watch.hi_extra
    assert (new_hi[speed] > lo[speed, None]).all()
    cap = CROSS_CAP * (hi - lo)[speed, None]
    np.testing.assert_allclose(watch.hi_extra[speed], np.broadcast_to(cap, (cap.size, kl.size)))
    assert not watch.hi_extra[~speed].any() and not watch.lo_extra.any()


def test_smoothing_keeps_the_swing_ends_and_removes_a_kink() -> None:
    import planner.api as api
    from planner.chain.delta import check_feasibility
    from planner.chain.footholds import gait_for
    from planner.optimisation.nlp import Formulation
    from planner.optimisation.solve import _smoothed_swings

    problem = api._problem(api.parse_request(PAPER_REQUEST))
    window = window_for(gait_for(problem, check_feasibility(problem)), WindowOptions())
    form = Formulation.__new__(Formulation)  # only window and T are read
    form.window, form.T = window, 0.005
    k0 = round(window.t0 / 0.005)
    n = k0 + round(window.duration / 0.005) + 10
    y = np.zeros((n, 9))
    ph = window.phases[2]  # the first crossing swing (leg 0)
    a, b = k0 + round(ph.start / 0.005), k0 + round(ph.end / 0.005)
    y[a : b + 1, 4] = np.sin(np.linspace(0.0, np.pi, b - a + 1))  # ankle z: a smooth arch
    mid = (a + b) // 2
    y[mid, 4] += 0.01  # a 1 cm kink at one sample
    out = _smoothed_swings(form, y, k0, 0.02)
    assert out[a, 4] == y[a, 4] and out[b, 4] == y[b, 4]  # lift-off, touch-down kept
    second = np.abs(np.diff(out[:, 4], 2))
    assert second[mid - 1] < 0.1 * np.abs(np.diff(y[:, 4], 2))[mid - 1]
    np.testing.assert_array_equal(out[:, [0, 1, 2, 3, 6, 7, 8]], y[:, [0, 1, 2, 3, 6, 7, 8]])
    assert np.abs(out[a : a + 20, 4] - y[a : a + 20, 4]).max() < 1e-3  # blended in


def test_the_callers_budget_bounds_the_second_stage() -> None:
    # Less than min_solve_time for the second stage: no solve, and the refusal says so.
    with pytest.raises(planner.errors.Problem) as err:
        planner.plan(PAPER_REQUEST, second_stage_budget_s=0.5 * ExecOptions().min_solve_time)
    assert err.value.extra["second_stage"]["status"] == "out_of_time"


def _refusing_second_stages(monkeypatch, report: dict | None = None) -> list:
    """Every second stage refuses at once; the calls (knee deg, hip tolerance, start,
    iteration cap, deadline, grace, met_stop, crossing single support) are recorded. The
    refusal's second-stage report is ``report`` (default: which call it was)."""
    from dataclasses import replace

    import planner.pipeline.second_stages as pl

    calls: list = []

    def refuse(problem, gait, motion, mb1, zref, refusal, deadline, iterations, *rest):
        start, grace, met_stop = rest
        g = problem.gait
        knee = round(math.degrees(g.straddle_knee_min))
        over = g.times.over_single
        calls.append((knee, g.hip_tolerance, start, iterations, deadline, grace, met_stop, over))
        info = report or {"call": len(calls)}
        raise replace(refusal, extra={**refusal.extra, "second_stage": info})

    monkeypatch.setattr(pl, "second_stage", refuse)
    return calls


@pytest.mark.parametrize("swings", ["auto", "low", "chain"])
def test_second_stages_run_straddle_by_straddle_the_first_with_an_iteration_share(
    swings: str, monkeypatch
) -> None:
    # They run in the order of straddles.attempts, the request's straddle at 45 deg
    # first, the chain's motion capped at FIRST_ITERATIONS Ipopt iterations there (a share
    # of the work that does not depend on the machine's speed), then the short straddle
    # (hip tolerance 0) with no cap, then the request's straddle with the crossing steps
    # at 1.2 s instead of 2.0 (planner.problem.CROSSING_TIMES: the request leaves them
    # unset). On each straddle the low swings go first with LOW_FIRST_ITERATIONS of their
    # own, then the chain's motion (swings: auto and low); swings: chain turns that round,
    # and the low swings get what the chain's motion left. The request's 25 deg straddle
    # has no P1/P2 (no chain motion): the low swings only. All within the whole budget,
    # the stages before the faster crossing less TIMING_RESERVE of it. Every solve stops
    # once it meets its rows, but those from the low swings of swings: low (their cost
    # settles).
    import time

    from planner.pipeline.attempts import (
        FIRST_ITERATIONS,
        LOW_FIRST_ITERATIONS,
        MET_ITERATIONS,
        TIMING_RESERVE,
    )

    calls = _refusing_second_stages(monkeypatch)
    t0 = time.perf_counter()
    with pytest.raises(planner.errors.Problem) as err:
        planner.plan({**PAPER_REQUEST, "swings": swings}, second_stage_budget_s=20.0)
    elapsed = time.perf_counter() - t0
    if swings == "chain":
        expected = [
            (45, 0.02, 2.0, "chain", FIRST_ITERATIONS),
            (45, 0.02, 2.0, "low", FIRST_ITERATIONS),  # (the refusing mock took none)
            (45, 0.0, 2.0, "chain", None),
            (45, 0.0, 2.0, "low", None),
            (45, 0.02, 1.2, "chain", None),
            (45, 0.02, 1.2, "low", None),
            (25, 0.02, 2.0, "low", None),
        ]
    else:
        expected = [
            (45, 0.02, 2.0, "low", LOW_FIRST_ITERATIONS),
            (45, 0.02, 2.0, "chain", FIRST_ITERATIONS),
            (45, 0.0, 2.0, "low", LOW_FIRST_ITERATIONS),
            (45, 0.0, 2.0, "chain", None),
            (45, 0.02, 1.2, "low", LOW_FIRST_ITERATIONS),
            (45, 0.02, 1.2, "chain", None),
            (25, 0.02, 2.0, "low", None),
        ]
    assert [(c[0], c[1], c[7], c[2], c[3]) for c in calls] == expected
    settled = [None if c[2] == "low" and swings == "low" else MET_ITERATIONS for c in calls]
    assert [c[6] for c in calls] == settled
    # The budget starts once the request's own chains have run: after t0, before the call
    # returned (however long the chains took on this machine).
    left = [c[4] - t0 for c in calls]
    reserve = TIMING_RESERVE * 20.0  # of the budget
    reserved = 20.0 - reserve
    assert reserved < left[0] < reserved + elapsed and all(x == left[0] for x in left[:4])
    assert all(abs(x - left[0] - reserve) < 1e-9 for x in left[4:])
    # The refusal is the chain's motion's on the request's own straddle.
    call = 1 if swings == "chain" else 2
    assert err.value.extra["second_stage"] == {"call": call}


def test_a_request_that_sets_the_crossing_timing_keeps_it(monkeypatch) -> None:
    # gait.step_times.over_single given (here its default, 2.0 s): no faster crossing is
    # tried, and the second stages have the whole budget.
    import time

    calls = _refusing_second_stages(monkeypatch)
    req = {**PAPER_REQUEST, "gait": {"step_times": {"over_single": 2.0}}}
    t0 = time.perf_counter()
    with pytest.raises(planner.errors.Problem):
        planner.plan(req, second_stage_budget_s=20.0)
    elapsed = time.perf_counter() - t0  # the chains' time, whatever the machine's speed
    assert len(calls) == 5 and {c[7] for c in calls} == {2.0}
    assert all(20.0 < c[4] - t0 < 20.0 + elapsed for c in calls)


def test_where_the_chain_overstretches_a_leg_the_low_swings_go_first(monkeypatch) -> None:
    # swings: chain, 0.25 x 0.05 m: the chain's swing puts an ankle out of reach; the low
    # swings are tried first with LOW_FIRST_ITERATIONS of their own (and LOW_FIRST_GRACE more once
    # their rows are met), then the chain's motion with the straddle's whole share.
    from planner.pipeline.attempts import FIRST_ITERATIONS, LOW_FIRST_GRACE, LOW_FIRST_ITERATIONS

    calls = _refusing_second_stages(monkeypatch)
    with pytest.raises(planner.errors.Problem) as err:
        planner.plan({**_request(0.25, 0.05), "swings": "chain"}, second_stage_budget_s=20.0)
    assert [c[:4] for c in calls[:2]] == [
        (45, 0.02, "low", LOW_FIRST_ITERATIONS),
        (45, 0.02, "chain", FIRST_ITERATIONS),
    ]
    assert [c[5] for c in calls[:2]] == [LOW_FIRST_GRACE, 0]
    assert "out of the leg's reach" in err.value.detail  # the chain's refusal


def test_iterations_a_refused_start_used_are_taken_from_the_next_ones_share(
    monkeypatch,
) -> None:
    # The chain's motion first (swings: chain, the paper's case); its second stage refused
    # after 100 iterations leaves the low swings FIRST_ITERATIONS - 100.
    from planner.pipeline.attempts import FIRST_ITERATIONS

    calls = _refusing_second_stages(monkeypatch, {"iterations": 100})
    with pytest.raises(planner.errors.Problem):
        planner.plan({**PAPER_REQUEST, "swings": "chain"}, second_stage_budget_s=20.0)
    assert [c[2:4] for c in calls[:2]] == [
        ("chain", FIRST_ITERATIONS),
        ("low", FIRST_ITERATIONS - 100),
    ]


def test_without_p1_p2_and_limits_only_reported_the_chains_refusal_stands() -> None:
    # 0.10 x 0.20 m: the paper's chain finds no collision-free intermediate posture for
    # the trailing leg on any straddle. With the limits only reported (the chain alone)
    # that is the refusal; by default the second stage starts from low swings (the
    # grid test above).
    with pytest.raises(planner.errors.Problem) as err:
        planner.plan(_request(0.10, 0.20, limits="report"))
    assert "no collision-free intermediate posture (P1/P2" in err.value.detail
    assert err.value.extra["stage"] == "points"
    assert "second_stage" not in err.value.extra


def test_a_solve_stops_at_its_iteration_cap(paper_plan, executable_document) -> None:
    # The paper's case solves in 11 iterations from the chain's plan; capped at 5 over
    # all rounds, its one solve is stopped there by the iteration callback (max_iter).
    from planner.optimisation.solve import make_executable

    p = paper_plan  # the chain's plan (limits: report), the second stage's warm start
    out = make_executable(p.problem, p.gait, p.final, iterations=5)
    assert (out.status, out.iterations, out.rounds) == ("max_iter", 5, 1)
    full = executable_document["second_stage"]  # the same solve, uncapped
    assert full["status"] == "solved" and full["iterations"] > 5


def test_a_solve_past_its_cap_goes_on_for_its_grace_only_while_its_rows_are_met() -> None:
    # The iteration callback alone, fed iterates whose one row is 0.5 out (0.17 at 40:
    # 0.30 x 0.02 m's low swings) or within GRACE_FLOOR (2e-6: 0.25 x 0.10 m's): the first
    # stops at its limit, the second goes on for the grace, and stops then.
    import casadi as ca

    from planner.optimisation.nlp import GRACE_FLOOR, Deadline

    def run(violation: float, limit: int, grace: int) -> tuple[int, bool]:
        d = Deadline(1, 1)
        d.watch(np.zeros(1), np.zeros(1), limit, grace)
        args = [ca.DM.zeros(*d.size_in(i)) for i in range(d.n_in())]
        args[list(ca.nlpsol_out()).index("g")] = ca.DM([violation])
        for n in range(1, 1000):
            if d.eval(args)[0]:
                return n, d.capped
        return 0, False

    assert run(0.5, 40, 50) == (41, True)  # iteration 0 is the first call
    assert run(0.5 * GRACE_FLOOR, 40, 50) == (91, True)
    assert run(2.0 * GRACE_FLOOR, 40, 0) == (41, True)
    assert run(0.5 * GRACE_FLOOR, 40, 0) == (41, True)


def test_a_solve_asked_to_stop_once_met_stops_after_its_rows_stay_met() -> None:
    # The iteration callback alone: fed violations that fall below MET_FLOOR at the 6th
    # call, a solve with met_stop 3 stops at the 8th (three calls met: 6, 7, 8), one
    # without goes on; a violation that dips under the floor once and rises again does
    # not stop it.
    import casadi as ca

    from planner.optimisation.nlp import MET_FLOOR, Deadline

    def run(violations: list[float], met_stop: int | None) -> tuple[int, bool]:
        d = Deadline(1, 1)
        d.watch(np.zeros(1), np.zeros(1), math.inf, 0.0, met_stop)
        args = [ca.DM.zeros(*d.size_in(i)) for i in range(d.n_in())]
        for n, v in enumerate(violations, start=1):
            args[list(ca.nlpsol_out()).index("g")] = ca.DM([v])
            if d.eval(args)[0]:
                return n, d.met
        return 0, d.met

    falling = [1.0, 0.1, 0.01, 1e-3, 1e-4] + [0.5 * MET_FLOOR] * 20
    assert run(falling, 3) == (8, True)
    assert run(falling, 1) == (6, True)
    assert run(falling, None) == (0, False)
    dip = [1.0, 0.5 * MET_FLOOR, 2 * MET_FLOOR, 0.5 * MET_FLOOR, 0.5 * MET_FLOOR, 1.0]
    assert run(dip, 3) == (0, False)


def test_a_solve_is_stalled_on_a_plateau_not_while_it_converges() -> None:
    from planner.optimisation.nlp import STALL_AFTER, STALL_FLOOR, STALL_WINDOW, is_stalled

    # Shapes of the largest row violation per iteration seen on the grid: the refused
    # 0.30 x 0.05 m straddle's plateau at 0.30; 0.25 x 0.05 m's kinematic solve (1.7 at 20
    # iterations, 0.03 at 40, met by 60); a solve still out but within STALL_FLOOR.
    plateau = [0.32 - 0.0005 * i for i in range(200)]
    converging = list(np.geomspace(1.7, 0.03, 40)) + list(np.geomspace(0.03, 1e-9, 40))
    close = [max(0.5 * STALL_FLOOR, 1.0 - 0.1 * i) for i in range(200)]
    first = next(n for n in range(1, 201) if is_stalled(plateau[:n]))
    assert first == STALL_AFTER + 1
    assert not any(is_stalled(converging[:n]) for n in range(1, len(converging) + 1))
    assert not any(is_stalled(close[:n]) for n in range(1, 201))
    # Rising again after a low: stalled once the low is a window old.
    dip = [1.0] * 30 + [2 * STALL_FLOOR] + [0.2] * 100
    assert is_stalled(dip[: 31 + STALL_WINDOW]) and not is_stalled(dip[: 30 + STALL_WINDOW])


def test_a_stalled_solve_is_reported_and_its_motion_judged(monkeypatch) -> None:
    # A stall test that stops every solve after three iterations: the round's status says
    # stalled, and the paper's case is refused with what that motion breaks.
    import planner.optimisation.nlp as nlp

    monkeypatch.setattr(nlp, "is_stalled", lambda history: len(history) > 3)
    with pytest.raises(planner.errors.Problem) as err:
        planner.plan(PAPER_REQUEST)
    info = err.value.extra["second_stage"]
    assert info["status"] == "stalled" and info["iterations"] <= 4


def test_rounds_stop_at_the_deadline(monkeypatch) -> None:
    # 0.30 x 0.10 m: no start gives an executable motion (each solve runs to its stall or
    # the deadline). A solve starts only with min_solve_time left before the deadline,
    # and Ipopt's iteration callback stops it there. On an injected clock that advances
    # 0.05 s each time it is read (once a round, once an iteration), the machine's speed
    # does not matter: with 2.5 s left, one solve of at most 48 iterations, stopped by the
    # deadline; with less than min_solve_time, no solve at all.
    import planner.optimisation.solve as ex
    from planner.optimisation.callback import IterationCallback

    class Clock:
        now = 0.0

        def __call__(self) -> float:
            self.now += 0.05
            return self.now

    clock = Clock()
    monkeypatch.setattr(IterationCallback, "clock", staticmethod(clock))
    real, seen = ex.make_executable, []
    left = [2.5, 0.5 * ExecOptions().min_solve_time]

    def spy(problem, gait, motion, opts, deadline, iterations, settle, *_rest):
        seen.append(real(problem, gait, motion, opts, clock() + left[0], None, settle))
        return seen[-1]

    monkeypatch.setattr(ex, "make_executable", spy)
    with pytest.raises(planner.errors.Problem):
        planner.plan(_request(0.30, 0.10))
    got = [(o.rounds, o.status, o.iterations) for o in seen]
    # (48 iterations of the clock fit before the deadline; fewer where Ipopt's restoration
    # phase read it too)
    assert seen and all(g[:2] == (1, "max_time") and g[2] <= 48 for g in got), got
    assert max(g[2] for g in got) == 48, got
    seen.clear()
    left.pop(0)
    with pytest.raises(planner.errors.Problem) as err:
        planner.plan(_request(0.30, 0.10))
    assert seen and all(o.rounds == 0 and o.status == "out_of_time" for o in seen)
    assert err.value.extra["second_stage"]["status"] == "out_of_time"
    # no wall-clock figure in a refusal: the same request, the same problem document
    assert not {"solve_time", "build_time"} & set(err.value.extra["second_stage"])
