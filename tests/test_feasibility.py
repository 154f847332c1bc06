"""Double-support feasibility (planner.chain.feasibility; paper §IV.A, Fig. 4, eqs. 2-4).

The straddle: both feet flat, the front heel at the safety boundary's far face o4 (1 mm
behind it: eq. 3 counts touching as a collision), the rear ankle X_aDS behind, the hip at
X_hDS = X_r + δ_DS X_aDS (eq. 4) and Z_hDS; valid when both leg outlines are out of the
boundary and both knees bent at least the straddle minimum. X_aDS is the shortest such
length on a 2.5 mm grid.

Numbers of the paper's case (O_h 0.20, O_w 0.05, margins 0.03, distance 1.0), built-in
hrp2 (thigh = shank = 0.30 m, ankle height 0.105 m, heel 0.105 m, toe 0.1356 m), default
gait (straddle knee minimum 45 deg = 0.7854 rad, straddle margin 0.01 m, hip tolerance
±0.02 m), shipped δ_DS table:
- boundary x0 = 1.0 − 0.03 = 0.97, x1 = 1.05 + 0.03 = 1.08, top = 0.23;
- front ankle = x1 + 0.001 + heel = 1.186 m;
- shortest conceivable step (rear toe 1 mm before o1): 1.186 − (0.97 − 0.001 − 0.1356)
  = 0.3526 m; the search found 0.6026 m = 0.3526 + 100 x 2.5 mm, i.e. rear ankle 0.5834 m,
  with the hip at 0.5525 m (2.5 mm grid from 0.405 m) and knees 0.8827 (rear) and 0.9285 rad
  (front). Regression values measured on this code (tolerance 1e-3): the 2006 planner's 3-D
  search (25 deg waist yaw, CoM 0.75 m) gave 0.555 m; a sagittal model without waist yaw and
  with the straddle knees bent >= 45 deg needs a 4.8 cm longer step.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest

import planner.chain.feasibility as F
from planner.answer.schemas import PlanRequest, to_problem
from planner.chain.delta import check_feasibility, table_for, table_key
from planner.robot.collision import Boundary, segments_hit_box


def problem(height=0.20, width=0.05, distance=1.0, **kw):
    return to_problem(
        PlanRequest.model_validate(
            {"obstacle": dict(height=height, width=width, distance=distance), **kw}
        )
    )


PAPER = problem()
DELTA = table_for(table_key(PAPER))


@pytest.fixture(scope="module")
def paper():
    f = F.solve(PAPER, DELTA)
    assert f.feasible, f.reason
    return f


# my own planar geometry (not the planner's kinematics) ---------------------------------
def _knee_forward(hip, ankle, lu, ll):
    """Knee position: the intersection of the thigh and shank circles in front of the line."""
    hx, hz = hip
    ax, az = ankle
    dx, dz = ax - hx, az - hz
    d = math.hypot(dx, dz)
    a = (lu * lu - ll * ll + d * d) / (2 * d)
    h = math.sqrt(max(lu * lu - a * a, 0.0))
    mx, mz = hx + a * dx / d, hz + a * dz / d
    c1 = (mx + h * dz / d, mz - h * dx / d)
    c2 = (mx - h * dz / d, mz + h * dx / d)
    return c1 if c1[0] > c2[0] else c2


def _angle_down(frm, to):
    """Absolute angle (ccw) of a link pointing from ``frm`` to ``to`` (0 = straight down)."""
    return math.atan2(to[0] - frm[0], -(to[1] - frm[1]))


def _outline(origin, phi, pts):
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[origin[0] + c * px - s * pz, origin[1] + s * px + c * pz] for px, pz in pts])


def _closed(poly: np.ndarray):
    if len(poly) == 2:
        return poly[:1], poly[1:]
    return poly, np.roll(poly, -1, axis=0)


def flat_leg(robot, hip, ankle_x):
    """World outline segments of a flat-footed leg: {link: (p, q)} and the knee bend (rad)."""
    ankle = (ankle_x, robot.ankle_height)
    knee = _knee_forward(hip, ankle, robot.thigh_length, robot.shank_length)
    th, sh = _angle_down(hip, knee), _angle_down(knee, ankle)
    o = robot.outlines
    segs = {
        "thigh": _closed(_outline(hip, th, o.thigh)),
        "shank": _closed(_outline(knee, sh, o.shank)),
        "foot": _closed(_outline(ankle, 0.0, o.foot)),
    }
    return segs, th - sh


def _grown(b: Boundary, m: float) -> Boundary:
    return Boundary(b.x0 - m, b.x1 + m, b.top + m)


# the paper's case ---------------------------------------------------------------------
def test_paper_case_is_feasible_with_the_recorded_straddle(paper) -> None:
    assert paper.reason is None
    assert paper.step_length == pytest.approx(0.6026, abs=1e-3)
    assert paper.hip_height == pytest.approx(0.5525, abs=1e-3)
    assert paper.rear_ankle_x == pytest.approx(0.5834, abs=1e-3)
    assert paper.front_ankle_x == pytest.approx(1.186, abs=1e-3)
    assert paper.knee_rear == pytest.approx(0.8827, abs=1e-3)
    assert paper.knee_front == pytest.approx(0.9285, abs=1e-3)
    # internal consistency, exact
    assert paper.front_ankle_x - paper.rear_ankle_x == pytest.approx(paper.step_length, abs=1e-12)
    assert paper.delta_ds == pytest.approx(DELTA(paper.step_length), abs=1e-12)
    assert paper.hip_x == pytest.approx(
        paper.rear_ankle_x + paper.delta_ds * paper.step_length, abs=1e-12
    )
    assert 0.4 < paper.delta_ds < 0.6
    # on the 2.5 mm grid from the shortest conceivable straddle (module docstring)
    steps = (paper.step_length - 0.3526) / 0.0025
    assert steps == pytest.approx(round(steps), abs=1e-6)
    # the pipeline's entry point answers the same
    assert check_feasibility(PAPER) == paper


def test_front_heel_is_one_millimetre_behind_the_far_face(paper) -> None:
    b = PAPER.boundary
    heel = paper.front_ankle_x - PAPER.robot.foot.heel
    assert F.HEEL_GAP == 0.001
    assert heel - b.x1 == pytest.approx(0.001, abs=1e-12)
    assert b.x1 == pytest.approx(1.08, abs=1e-12)


def test_knees_are_bent_at_least_the_straddle_minimum(paper) -> None:
    q_ds = PAPER.gait.straddle_knee_min
    assert q_ds == pytest.approx(math.radians(45), abs=1e-4)
    assert PAPER.robot.knee_min == pytest.approx(math.radians(15))
    assert paper.knee_rear >= q_ds and paper.knee_front >= q_ds
    # recomputed with my own geometry
    hip = (paper.hip_x, paper.hip_height)
    for xa, reported in (
        (paper.rear_ankle_x, paper.knee_rear),
        (paper.front_ankle_x, paper.knee_front),
    ):
        _, knee = flat_leg(PAPER.robot, hip, xa)
        assert knee == pytest.approx(reported, abs=1e-9)


@pytest.mark.parametrize("offset", [-0.02, 0.0, 0.02])  # the hip tolerance (GaitOptions)
def test_both_straddle_legs_are_out_of_the_boundary(paper, offset) -> None:
    """Each leg checked on its own, with my own leg geometry, against the boundary (foot) and
    the boundary grown by the straddle margin (thigh, shank), and with the module's _leg_ok."""
    robot, b = PAPER.robot, PAPER.boundary
    assert PAPER.gait.hip_tolerance == pytest.approx(0.02)
    m = PAPER.gait.straddle_margin
    hip = (paper.hip_x + offset, paper.hip_height)
    d_max = F.knee_reach(robot, PAPER.gait.straddle_knee_min)
    for xa in (paper.rear_ankle_x, paper.front_ankle_x):
        segs, knee = flat_leg(robot, hip, xa)
        assert knee >= PAPER.gait.straddle_knee_min - 1e-9
        for link, (p, q) in segs.items():
            box = b if link == "foot" else _grown(b, m)
            assert not segments_hit_box(p, q, box).any(), (xa, link)
        assert bool(F._leg_ok(robot, b, xa, hip[0], hip[1], d_max, m))
    # the rear foot stands before the boundary, the front foot past it
    rear, _ = flat_leg(robot, hip, paper.rear_ankle_x)
    front, _ = flat_leg(robot, hip, paper.front_ankle_x)
    assert rear["foot"][0][:, 0].max() < b.x0
    assert front["foot"][0][:, 0].min() > b.x1


def test_no_shorter_straddle_is_valid_at_any_hip_height(paper) -> None:
    """Brute force: every length on the 2.5 mm grid below X_aDS, every hip height from 0.30
    to 0.70 m every millimetre, hip at X_hDS and ±tolerance: none is valid."""
    robot, b = PAPER.robot, PAPER.boundary
    tol, m = PAPER.gait.hip_tolerance, PAPER.gait.straddle_margin
    d_max = F.knee_reach(robot, PAPER.gait.straddle_knee_min)
    x_f = paper.front_ankle_x
    zs = np.arange(0.30, 0.70, 0.001)
    n = round((paper.step_length - 0.3526) / 0.0025)
    assert n == 100
    for i in range(n):  # one length at a time (an independent loop over candidates)
        L = 0.3526 + 0.0025 * i
        x_r = x_f - L
        x_h = x_r + DELTA(L) * L
        ok = np.ones(zs.shape, dtype=bool)
        for off in (-tol, 0.0, tol):
            ok &= F._valid(robot, b, x_r, x_f, x_h + off, zs, d_max, m)
        assert not ok.any(), f"a {L:.4f} m straddle is valid at hip heights {zs[ok]}"
    # ... while the one found is valid at its height
    ok = all(
        bool(
            F._valid(
                robot, b, paper.rear_ankle_x, x_f, paper.hip_x + off, paper.hip_height, d_max, m
            )
        )
        for off in (-tol, 0.0, tol)
    )
    assert ok


def test_the_search_is_vectorised(monkeypatch) -> None:
    """The search evaluates thousands of (length, height, hip offset) candidates; it must
    do so in a few array calls, not one call per grid point."""
    calls = {"valid": 0, "leg_ok": 0, "candidates": 0}
    real_valid, real_leg = F._valid, F._leg_ok

    def valid(*a, **k):
        calls["valid"] += 1
        return real_valid(*a, **k)

    def leg_ok(robot, b, xa, x_h, z_h, *rest):
        calls["leg_ok"] += 1
        calls["candidates"] += np.broadcast(np.asarray(xa), np.asarray(x_h), np.asarray(z_h)).size
        return real_leg(robot, b, xa, x_h, z_h, *rest)

    monkeypatch.setattr(F, "_valid", valid)
    monkeypatch.setattr(F, "_leg_ok", leg_ok)
    f = F.solve(PAPER, DELTA)
    assert f.feasible
    assert calls["candidates"] > 2000  # the grid is large ...
    assert calls["valid"] <= 10  # ... and checked in a handful of calls
    assert calls["leg_ok"] <= 30


# refusals ------------------------------------------------------------------------------
def _no(f) -> None:
    assert not f.feasible
    assert isinstance(f.reason, str) and len(f.reason) > 40
    assert all(
        math.isnan(v) for v in (f.step_length, f.hip_height, f.rear_ankle_x, f.front_ankle_x)
    )


def test_too_high_obstacle_is_refused_with_a_reason() -> None:
    f = F.solve(problem(height=0.60), DELTA)
    _no(f)
    assert re.search(r"\d\.\d{3} m", f.reason)  # with the numbers that decide


def test_too_high_obstacle_reason_points_at_the_height() -> None:
    f = F.solve(problem(height=0.60), DELTA)
    assert "high" in f.reason
    assert "lower obstacle" in f.reason or "vertical margin" in f.reason


def test_large_obstacle_is_refused_with_an_actionable_reason() -> None:
    f = F.solve(problem(height=0.30, width=0.30), DELTA)
    _no(f)
    # the hip could stand over the boundary: it is the straddle that cannot be made clear
    assert "too large for the straddle" in f.reason
    assert "0.330 m" in f.reason  # the boundary's top: 0.30 + 0.03
    assert "lower or narrower obstacle" in f.reason


def test_large_obstacle_reason_numbers_agree() -> None:
    f = F.solve(problem(height=0.30, width=0.30), DELTA)
    m = re.search(r"hip at most (\d\.\d+) m high \(knees >= (\d+) deg\)", f.reason)
    assert m
    hip, deg = float(m.group(1)), float(m.group(2))
    robot = PAPER.robot
    assert hip == pytest.approx(
        robot.ankle_height + F.knee_reach(robot, math.radians(deg)), abs=1e-3
    )


def test_obstacle_too_close_is_refused_with_the_distance_needed() -> None:
    f = F.solve(problem(distance=0.05), DELTA)
    _no(f)
    assert "too close" in f.reason
    m = re.search(r"at least (\d+\.\d+) m away", f.reason)
    assert m
    need = float(m.group(1))
    # the paper case stands its rear foot at 0.5834 m with the obstacle at 1.0 m: at least
    # 1.0 − 0.5834 = 0.4166 m are needed from x = 0; the suggestion is within 1 cm of that
    assert 0.40 < need < 0.43


def test_obstacle_too_close_advice_is_sufficient() -> None:
    f = F.solve(problem(distance=0.05), DELTA)
    need = float(re.search(r"at least (\d+\.\d+) m away", f.reason).group(1))
    g = F.solve(problem(distance=need + 0.0005), DELTA)  # + half the printed resolution
    assert g.feasible, g.reason


def test_small_obstacle_keeps_the_shortest_conceivable_straddle() -> None:
    # O_h 0.02: the rear toe 1 mm before o1 and the front heel 1 mm after o4 already clear
    # the boundary: X_aDS = 0.11 (boundary) + 0.002 + 0.2406 (foot) = 0.3526 m
    f = F.solve(problem(height=0.02), DELTA)
    assert f.feasible
    assert f.step_length == pytest.approx(0.3526, abs=1e-9)


def test_a_longer_hip_tolerance_never_shortens_the_straddle(paper) -> None:
    # monotonicity: requiring validity over a wider band of hip positions cannot make a
    # shorter straddle valid
    wide = replace(PAPER, gait=replace(PAPER.gait, hip_tolerance=0.04))
    f = F.solve(wide, DELTA)
    assert (not f.feasible) or f.step_length >= paper.step_length - 1e-9
