"""Crossing-swing polynomials and the hip-height variation (planner.chain.swing; paper §IV.B).

Eq. 5: X_a, Z_a and q_a are 7th-order polynomials meeting position, velocity and
acceleration at lift-off and touch-down (the foot at rest on the floor, flat) and passing
two collision-free points P1 (t1) and P2 (t2). The planner writes the ankle polynomials
relative to f X_h (f = FRAME[role]: 1, the hip's translating frame, for the trailing leg;
0, the world, for the leading leg): the world ankle is f X_h(t) + rx(t), and "at rest" means
rx' = −f X_h', rx'' = −f X_h'' at the ends (hip derivatives by central differences).
Eq. 6a: ΔZ_h, 6th order, zero position, velocity and acceleration at both ends of the
trailing single support, its peak covering the lift the knee needs.

Swings are rebuilt from the paper plan (conftest ``paper_plan``) with plan_crossings on its
final hip, once per session (conftest ``paper_crossing``).
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.chain.footholds import Step
from planner.chain.motion import hip_height_profile
from planner.chain.points import POINT_MARGIN, HipPath
from planner.chain.swing import FRAME, hip_variation, lift_needed
from planner.robot.collision import Boundary, segments_hit_box
from planner.robot.kinematics import LegAngles


@pytest.fixture(scope="module")
def crossing(paper_crossing):
    p, base_z, r = paper_crossing
    assert len(r.swings) == 2
    return p, HipPath(p.t, p.final.hip_x, base_z), r


def _central(y: np.ndarray, k: int, T: float) -> tuple[float, float, float]:
    return (
        float(y[k]),
        float(y[k + 1] - y[k - 1]) / (2 * T),
        float(y[k + 1] - 2 * y[k] + y[k - 1]) / (T * T),
    )


def test_roles_and_frames(crossing) -> None:
    p, _, r = crossing
    lead, trail = r.swings
    assert (lead.role, trail.role) == ("leading", "trailing")
    assert lead.step.kind == "first_over" and trail.step.kind == "second_over"
    assert lead.step.foot == p.problem.first_leg != trail.step.foot
    assert (lead.frame, trail.frame) == (FRAME["leading"], FRAME["trailing"]) == (0.0, 1.0)


@pytest.mark.parametrize("i", [0, 1], ids=["leading", "trailing"])
def test_swing_polynomials_meet_their_conditions(crossing, i) -> None:
    p, hp, r = crossing
    sw = r.swings[i]
    step, f, T = sw.step, sw.frame, p.problem.sample_time
    za = p.problem.robot.ankle_height
    assert sw.rx.degree == sw.rz.degree == sw.pitch.degree == 7  # eq. 5
    t0, t1, t2, t3 = sw.times
    assert t0 < t1 < t2 < t3
    # rest at lift-off and touch-down: world position, zero velocity and acceleration
    for tk, x_end in ((t0, step.x_from), (t3, step.x_to)):
        k = round(tk / T)
        assert p.t[k] == pytest.approx(tk, abs=1e-9)
        hx, hz = _central(hp.x, k, T), _central(hp.z, k, T)
        for order in range(3):
            wx = f * hx[order] + float(sw.rx(tk, order))
            wz = f * hz[order] + float(sw.rz(tk, order))
            want = (x_end, za) if order == 0 else (0.0, 0.0)
            assert wx == pytest.approx(want[0], abs=1e-8), (tk, order)
            assert wz == pytest.approx(want[1], abs=1e-8), (tk, order)
            assert float(sw.pitch(tk, order)) == pytest.approx(0.0, abs=1e-9)  # flat, at rest
    # P1 and P2 exactly
    for pt in (sw.p1, sw.p2):
        k = round(pt.t / T)
        ax, az = sw.ankle(np.array([pt.t]), hp.x[k : k + 1], hp.z[k : k + 1])
        assert float(ax[0]) == pytest.approx(pt.x, abs=1e-9)
        assert float(az[0]) == pytest.approx(pt.z, abs=1e-9)
        assert float(sw.pitch(pt.t)) == pytest.approx(pt.pitch, abs=1e-9)


def _leg_outline(robot, hip, ankle, pitch):
    """My own two-link solution (knee forward) and outline segments {link: (p, q)}."""
    (hx, hz), (ax, az) = hip, ankle
    lu, ll = robot.thigh_length, robot.shank_length
    dx, dz = ax - hx, az - hz
    d = np.hypot(dx, dz)
    assert abs(lu - ll) < d <= lu + ll
    a = (lu * lu - ll * ll + d * d) / (2 * d)
    h = np.sqrt(lu * lu - a * a)
    c1 = (hx + a * dx / d + h * dz / d, hz + a * dz / d - h * dx / d)
    c2 = (hx + a * dx / d - h * dz / d, hz + a * dz / d + h * dx / d)
    kx, kz = c1 if c1[0] > c2[0] else c2
    out = {}
    for name, (ox, oz), phi in (
        ("thigh", (hx, hz), np.arctan2(kx - hx, hz - kz)),
        ("shank", (kx, kz), np.arctan2(ax - kx, kz - az)),
        ("foot", (ax, az), pitch),
    ):
        pts = np.asarray(getattr(robot.outlines, name))
        c, s = np.cos(phi), np.sin(phi)
        w = np.column_stack(
            [ox + c * pts[:, 0] - s * pts[:, 1], oz + s * pts[:, 0] + c * pts[:, 1]]
        )
        out[name] = (w[:1], w[1:]) if len(w) == 2 else (w, np.roll(w, -1, axis=0))
    return out


@pytest.mark.parametrize("i", [0, 1], ids=["leading", "trailing"])
def test_p1_and_p2_are_collision_free(crossing, i) -> None:
    p, hp, r = crossing
    sw, b, robot = r.swings[i], p.problem.boundary, p.problem.robot
    T = p.problem.sample_time
    # POINT_MARGIN from the boundary (a little less: the grown box's corners are square)
    grown = Boundary(
        b.x0 - 0.9 * POINT_MARGIN, b.x1 + 0.9 * POINT_MARGIN, b.top + 0.9 * POINT_MARGIN
    )
    feet = []
    for pt in (sw.p1, sw.p2):
        k = round(pt.t / T)
        segs = _leg_outline(robot, (hp.x[k], hp.z[k]), (pt.x, pt.z), pt.pitch)
        for link, (a, c) in segs.items():
            assert not segments_hit_box(a, c, grown).any(), (pt, link)
        feet.append(segs["foot"][0])
    # P1: the foot still in front of the boundary; P2: past (or above) its far face
    foot1, foot2 = feet
    assert foot1[:, 0].max() <= b.x0
    assert foot2[:, 0].min() > b.x1 or (foot2[:, 0].min() > b.x0 and foot2[:, 1].min() > b.top)
    assert sw.p2.x >= b.x1


def test_plan_hip_variation_is_a_sixth_order_bump(paper_plan) -> None:
    """In the final plan, hip z minus the height profile (nominal -> Z_hDS -> nominal) is
    ΔZ_h (eq. 6b): zero outside the trailing single support, a degree-6 polynomial inside,
    with zero position, velocity and acceleration at both ends."""
    p = paper_plan
    base = hip_height_profile(p.problem.robot, p.gait, p.t, p.feasibility.hip_height)
    dz = p.final.hip_z - base
    trail = next(s for s in p.gait.steps if s.kind == "second_over")
    T = p.problem.sample_time
    k0, k3 = round(trail.t_lift / T), round(trail.t_land / T)
    out = np.ones(p.t.shape, dtype=bool)
    out[k0 : k3 + 1] = False
    assert np.abs(dz[out]).max() < 1e-12
    seg = dz[k0 : k3 + 1]
    h = seg.max()
    assert h > 0.01  # the paper case needs a lift (Fig. 5c)
    tau = (p.t[k0 : k3 + 1] - trail.t_lift) / (trail.t_land - trail.t_lift)
    c = np.polynomial.polynomial.polyfit(tau, seg, 6)
    assert np.abs(np.polynomial.polynomial.polyval(tau, c) - seg).max() < 1e-9 * max(1.0, h)
    # a 6th-order polynomial with triple zeros at both ends is c s^3 (1 - s)^3: 3 zero
    # derivatives at each end (0th, 1st, 2nd)
    for order in range(3):
        d = np.polynomial.polynomial.polyder(c, order) if order else c
        assert abs(np.polynomial.polynomial.polyval(0.0, d)) < 1e-7
        assert abs(np.polynomial.polynomial.polyval(1.0, d)) < 1e-7
    assert p.diagnostics["hip_height_raised"] is True
    # the ankle rises with the hip (eq. 6c): the trailing foot still lands on the floor
    foot = p.final.foot(trail.foot)
    assert foot.z[k3] == pytest.approx(p.problem.robot.ankle_height, abs=1e-9)


# hip_variation on synthetic needs ---------------------------------------------------------
STEP = Step("left", 0.58, 1.19, 1.0, 3.0, 0.04, "second_over")
TS = np.arange(1.0, 3.0 + 1e-9, 0.005)


def test_hip_variation_is_none_without_need() -> None:
    assert hip_variation(STEP, TS, np.zeros(TS.shape), 1.0) is None


@pytest.mark.parametrize("centre", [1.6, 2.0, 2.3, 2.6])
def test_hip_variation_conditions_and_cover(centre) -> None:
    need = np.where(
        np.abs(TS - centre) < 0.15, 0.05 * np.cos((TS - centre) / 0.15 * np.pi / 2), 0.0
    )
    need = np.maximum(need, 0.0)
    poly, h = hip_variation(STEP, TS, need, 10.0)  # no cap
    assert poly.degree == 6  # eq. 6a
    for tk in (STEP.t_lift, STEP.t_land):
        for order in range(3):
            assert float(poly(tk, order)) == pytest.approx(0.0, abs=1e-9)
    v = poly(TS)
    # covers the need wherever the bump is not vanishingly small (the module's 1e-3 cut)
    shape = v / h
    m = shape > 1e-3
    assert np.all(v[m] >= need[m] - 1e-12)
    # and is the smallest bump that does: it touches the need somewhere
    assert np.min((v - need)[m & (need > 0)]) == pytest.approx(0.0, abs=1e-9)
    assert h > 0.0 and v.max() >= 0.05 - 1e-12


def test_hip_variation_is_capped_by_the_stance_knee() -> None:
    need = np.where(np.abs(TS - 2.0) < 0.2, 0.3, 0.0)
    poly, h = hip_variation(STEP, TS, need, 0.04)
    assert h == 0.04
    # the unit bump is 1 at the time of the largest need (the first such sample here)
    tp = TS[int(np.argmax(need))]
    assert float(poly(tp)) == pytest.approx(0.04, abs=1e-12)
    assert float(poly(TS).max()) >= 0.04


# lift_needed on hand-made legs -------------------------------------------------------------
BOX = Boundary(1.0, 1.1, 0.25)


def test_lift_needed_by_hand(paper_plan) -> None:
    robot = paper_plan.problem.robot
    straight = LegAngles(np.array([0.0]), np.array([0.0]), np.array([0.0]))
    # a straight leg hanging at x = 1.05 from a hip 0.80 m high: ankle at 0.20 m, sole at
    # 0.20 − 0.105 = 0.095 m, over the box; lifting it 0.25 + 0.01 − 0.095 = 0.165 m clears
    # the top by the margin
    need = lift_needed(robot, BOX, np.array([1.05]), np.array([0.80]), straight, 0.01)
    assert float(need[0]) == pytest.approx(0.165, abs=1e-12)
    # the same leg lifted by that much needs nothing more (joint angles unchanged)
    again = lift_needed(robot, BOX, np.array([1.05]), np.array([0.965]), straight, 0.01)
    assert float(again[0]) == pytest.approx(0.0, abs=1e-12)
    # well in front of the box, and high above it: no lift
    two = LegAngles(np.zeros(2), np.zeros(2), np.zeros(2))
    far = lift_needed(robot, BOX, np.array([0.6, 1.05]), np.array([0.8, 1.5]), two, 0.01)
    np.testing.assert_array_equal(far, [0.0, 0.0])


def test_lift_needed_bent_knee_over_the_top(paper_plan) -> None:
    robot = paper_plan.problem.robot
    # thigh pointing 90 deg forward (knee in front of the hip, at the hip's height) and the
    # shank hanging straight down: hip (0.95, 0.5), knee (1.25, 0.5) — past the box; the
    # thigh axis crosses x in [1.0, 1.1] at z = 0.5 (above 0.26): no lift for the thigh;
    # the knee-cap and shank are at x >= 1.25 − 0.0772: not over the box. Lower the hip to
    # 0.2: the thigh axis over the box at 0.2 needs 0.26 − 0.2 = 0.06.
    leg = LegAngles(np.array([np.pi / 2]), np.array([0.0]), np.array([0.0]))
    hi = lift_needed(robot, BOX, np.array([0.95]), np.array([0.5]), leg, 0.01)
    lo = lift_needed(robot, BOX, np.array([0.95]), np.array([0.2]), leg, 0.01)
    assert float(hi[0]) == pytest.approx(0.0, abs=1e-12)
    assert float(lo[0]) == pytest.approx(0.06, abs=1e-12)
