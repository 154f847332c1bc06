"""The online collision-free trajectory adapter (planner.chain.adapter; paper §IV.C, eqs. 7-9).

Eq. 7: a 6th-order polynomial refitted with position, velocity and acceleration of the
previous one at t_n and at the phase end and the position P(t_cd) + δp in between; the
change is δp times a bump that vanishes with its first two derivatives at both ends and is
1 in the middle (``bump``). Eqs. 8-9: the ankle displacement δp = J_p J_s⁻¹ δs that moves
the penetrating point s out of the safety boundary (``ankle_shift``).
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.chain.adapter import EXIT_MARGIN, adapt, ankle_shift, bump
from planner.chain.footholds import Step
from planner.chain.points import SwingPoint
from planner.chain.polynomials import Condition, Poly, boundary, fit
from planner.chain.swing import Swing
from planner.robot.builtin import get_builtin
from planner.robot.collision import Boundary, leg_segments, segments_hit_box
from planner.robot.kinematics import leg_ik

ROBOT = get_builtin("hrp2")
B = Boundary(0.97, 1.08, 0.23)  # the paper case's boundary: 0.20 x 0.05 obstacle at 1.0, 3 cm


# bump ------------------------------------------------------------------------------------
def test_bump_value_velocity_acceleration() -> None:
    assert float(bump(np.array(0.0))) == 0.0
    assert float(bump(np.array(1.0))) == 0.0
    assert float(bump(np.array(0.5))) == pytest.approx(1.0, abs=1e-15)
    # zero velocity and acceleration at both ends: near an end b ~ 64 h^3, so the first
    # difference quotient is ~ 64 h^2 and the second ~ 384 h (they would be O(1) otherwise)
    for h in (1e-2, 1e-3):
        s0 = np.array([0.0, h, 2 * h])
        s1 = 1.0 - s0
        for s in (s0, s1):
            v = bump(s)
            assert abs(v[1] - v[0]) / h < 70 * h * h
            assert abs(v[2] - 2 * v[1] + v[0]) / (h * h) < 1000 * h
    # the maximum is in the middle, 1; it is symmetric, and 0 outside [0, 1]
    s = np.linspace(0, 1, 1001)
    v = bump(s)
    assert v.max() == pytest.approx(1.0, abs=1e-15) and int(np.argmax(v)) == 500
    np.testing.assert_allclose(v, v[::-1], atol=1e-15)
    assert np.all(v >= 0)
    np.testing.assert_array_equal(bump(np.array([-0.5, 1.5])), [0.0, 0.0])


def test_refit_of_eq7_changes_the_polynomial_by_a_bump() -> None:
    """The docstring's claim, checked with the polynomial fitter: a 6th-order refit through
    the previous polynomial's position, velocity and acceleration at t_n and t_e and
    P(t_cd) + δp at the midpoint differs from it by δp · bump((t − t_n) / (t_e − t_n))."""
    rng = np.random.default_rng(5)
    t_n, t_e, dp = 0.3, 0.7, 0.012
    base = Poly(0.0, 1.0, rng.normal(size=7))
    tm = 0.5 * (t_n + t_e)
    conds = [Condition(t_n, k, float(base(t_n, k))) for k in range(3)]
    conds += [Condition(t_e, k, float(base(t_e, k))) for k in range(3)]
    new = fit(t_n, t_e, [*conds, Condition(tm, 0, float(base(tm)) + dp)])
    t = np.linspace(t_n, t_e, 101)
    np.testing.assert_allclose(new(t) - base(t), dp * bump((t - t_n) / (t_e - t_n)), atol=1e-10)


# ankle_shift -------------------------------------------------------------------------------
def _depth(hip, ankle, pitch) -> float:
    """How deep the leg is inside the boundary: over points sampled on every outline segment,
    the largest distance to the nearest of the near, top and far faces (0 when outside)."""
    leg = leg_ik(ROBOT, hip[0], hip[1], ankle[0], ankle[1], pitch, clip=True)
    s = leg_segments(ROBOT, hip[0], hip[1], leg)
    u = np.linspace(0.0, 1.0, 401)[None, :, None]
    pts = (s.p[:, None, :] + u * (s.q - s.p)[:, None, :]).reshape(-1, 2)
    x, z = pts[:, 0], pts[:, 1]
    inside = (x > B.x0) & (x < B.x1) & (z > 0) & (z < B.top)
    d = np.minimum.reduce([x - B.x0, B.x1 - x, B.top - z])
    return float(d[inside].max()) if inside.any() else 0.0


def test_ankle_shift_none_when_clear() -> None:
    hip, ankle = (0.70, 0.62), (0.65, 0.105)
    leg = leg_ik(ROBOT, *hip, *ankle, 0.0)
    assert _depth(hip, ankle, 0.0) == 0.0
    for phase in range(3):
        assert ankle_shift(ROBOT, B, hip, leg, phase) is None


@pytest.mark.parametrize("dz", [0.003, 0.01])
def test_ankle_shift_lifts_a_sole_out_of_the_top(dz) -> None:
    # leg hanging over the box, sole dz into its top: the foot moves rigidly with the ankle,
    # so δp = (0, dz + EXIT_MARGIN) exactly, and the leg ends EXIT_MARGIN above the top
    hip, ankle = (1.02, 0.70), (1.02, B.top + ROBOT.ankle_height - dz)
    leg = leg_ik(ROBOT, *hip, *ankle, 0.0)
    assert _depth(hip, ankle, 0.0) == pytest.approx(dz, abs=1e-9)
    dp = ankle_shift(ROBOT, B, hip, leg, 1)
    np.testing.assert_allclose(dp, [0.0, dz + EXIT_MARGIN], atol=1e-12)
    assert _depth(hip, (ankle[0] + dp[0], ankle[1] + dp[1]), 0.0) == 0.0


def test_ankle_shift_moves_shallow_penetrations_out() -> None:
    """Random legs near the boundary that penetrate it by 1-10 mm, phase by where the ankle
    is (in front: 0, over: 1, past: 2): after applying δp (hip held, leg solved again) the
    leg is less deep almost always, and out in most cases (eq. 9 is a linearisation)."""
    rng = np.random.default_rng(0)
    tried = better = out = 0
    while tried < 40:
        hip = (rng.uniform(0.7, 1.35), rng.uniform(0.45, 0.75))
        r, a = rng.uniform(0.2, 0.59), rng.uniform(-1.2, 1.2)
        ankle = (hip[0] + r * np.sin(a), hip[1] - r * np.cos(a))
        pitch = rng.uniform(-0.5, 0.3)
        if ankle[1] < ROBOT.ankle_height:
            continue
        d0 = _depth(hip, ankle, pitch)
        if not 0.001 < d0 < 0.01:
            continue
        phase = 0 if ankle[0] < B.x0 - 0.05 else (2 if ankle[0] > B.x1 + 0.05 else 1)
        leg = leg_ik(ROBOT, *hip, *ankle, pitch)
        dp = ankle_shift(ROBOT, B, hip, leg, phase)
        assert dp is not None
        moved = (ankle[0] + dp[0], ankle[1] + dp[1])
        if np.hypot(moved[0] - hip[0], moved[1] - hip[1]) > ROBOT.leg_reach:
            continue  # the adapter's reach check handles those
        tried += 1
        d1 = _depth(hip, moved, pitch)
        better += d1 < d0
        out += d1 == 0.0
    assert better >= 0.9 * tried
    assert out >= 0.8 * tried


# adapt ---------------------------------------------------------------------------------------
def _hits(sw, t, hx, hz, x, z, lift):
    leg = leg_ik(ROBOT, hx, hz, x, z + lift, sw.pitch(t), clip=True)
    s = leg_segments(ROBOT, hx, hz, leg)
    return segments_hit_box(s.p, s.q, B).any(axis=-1)


def _synthetic(p1x, p1z, p2x, p2z, hz):
    """A world-frame trailing swing over 2 s, hip running 0.80 -> 1.20 m (rest to rest) at a
    constant height, P1 at 2/3 s and P2 at 4/3 s, foot flat."""
    za = ROBOT.ankle_height
    T = 0.005
    t = np.arange(0.0, 2.0 + 1e-9, T)
    s = t / 2.0
    hip_x = 0.80 + 0.40 * (10 * s**3 - 15 * s**4 + 6 * s**5)
    hip_z = np.full(t.shape, hz)
    step = Step("left", 0.58, 1.19, 0.0, 2.0, 0.04, "second_over")
    p1, p2 = SwingPoint(2 / 3, p1x, p1z, 0.0), SwingPoint(4 / 3, p2x, p2z, 0.0)

    def poly(a, b, c, d):
        mid = [Condition(p1.t, 0, b), Condition(p2.t, 0, c)]
        return fit(0.0, 2.0, boundary(0.0, a) + mid + boundary(2.0, d))

    sw = Swing(
        step,
        "trailing",
        p1,
        p2,
        poly(step.x_from, p1x, p2x, step.x_to),
        poly(za, p1z, p2z, za),
        poly(0.0, 0.0, 0.0, 0.0),
        0.0,
    )
    return sw, t, hip_x, hip_z


def test_adapt_leaves_a_clean_swing_alone() -> None:
    sw, t, hx, hz = _synthetic(0.80, 0.32, 1.25, 0.45, 0.635)
    x, z = sw.ankle(t, hx, hz)
    assert not _hits(sw, t, hx, hz, x, z, 0.0).any()
    ad = adapt(ROBOT, B, sw, t, hx, hz, np.zeros(t.shape))
    assert ad.corrections == 0
    np.testing.assert_array_equal(ad.x, x)
    np.testing.assert_array_equal(ad.z, z)


def test_adapt_reduces_the_collisions_of_a_synthetic_swing() -> None:
    sw, t, hx, hz = _synthetic(0.80, 0.30, 1.25, 0.42, 0.62)
    x, z = sw.ankle(t, hx, hz)
    before = int(_hits(sw, t, hx, hz, x, z, 0.0).sum())
    ad = adapt(ROBOT, B, sw, t, hx, hz, np.zeros(t.shape))
    after = int(_hits(sw, t, hx, hz, ad.x, ad.z, 0.0).sum())
    assert before > 10
    assert after < before
    assert ad.corrections > 0
    # the rest ends are kept: every correction is a bump inside the swing
    for a, b in ((ad.x, x), (ad.z, z)):
        assert a[0] == b[0] and a[-1] == b[-1]
        assert a[1] - a[0] == pytest.approx(b[1] - b[0], abs=1e-9)
        assert a[-1] - a[-2] == pytest.approx(b[-1] - b[-2], abs=1e-9)


@pytest.mark.parametrize("i", [0, 1], ids=["leading", "trailing"])
def test_adapt_on_the_paper_swings_without_hip_lift(paper_crossing, i) -> None:
    """The paper case's crossing swings, replanned on its final hip (conftest), their base
    polynomials collide (the trailing one needs ΔZ_h, left out here): the adapter removes
    most of it, counting its corrections, and keeps the rest ends."""
    p, base_z, r = paper_crossing
    assert p.problem.boundary == B
    sw = r.swings[i]
    T = p.problem.sample_time
    sl = slice(round(sw.step.t_lift / T), round(sw.step.t_land / T) + 1)
    t, hx, hz = p.t[sl], p.final.hip_x[sl], base_z[sl]
    x, z = sw.ankle(t, hx, hz)
    zero = np.zeros(t.shape)
    before = int(_hits(sw, t, hx, hz, x, z, zero).sum())
    ad = adapt(ROBOT, B, sw, t, hx, hz, zero)
    after = int(_hits(sw, t, hx, hz, ad.x, ad.z, zero).sum())
    print(f"{sw.role}: colliding samples {before} -> {after}, {ad.corrections} corrections")
    assert before > 0
    assert after < before
    assert ad.corrections > 0
    assert (ad.x[0], ad.z[0], ad.x[-1], ad.z[-1]) == (x[0], z[0], x[-1], z[-1])


def test_the_foot_turns_only_once_its_sole_is_off_the_floor() -> None:
    """Found by random requests: 0.006 x 0.143 m with 7.25 cm side margins at 2.6 m. The
    rear ankle rests 0.5 deg from its limit at the trailing lift-off (a long straddle), so
    the foot must turn right away; it used to turn 2 deg at the first free sample, with the
    ankle still on the floor (toe 4.7 mm under it: refused). Now the foot turns from where
    the ankle is FREE_RISE up, fading in: planned, every sole above the floor, and the
    trailing foot's pitch continuous at lift-off."""
    import planner
    from planner.robot.limits import sole_height

    req = {
        "obstacle": {"height": 0.006, "width": 0.1432, "distance": 2.6071},
        "safety_margin": {"horizontal": 0.0725, "vertical": 0.0038},
        "limits": "report",  # the chain's own foot turn
    }
    p = planner.plan(req)
    trailing = next(s for s in p.gait.steps if s.kind == "second_over")
    f = p.final.foot(trailing.foot)
    for side in ("left", "right"):
        g = p.final.foot(side)
        assert sole_height(ROBOT, g.x, g.z, g.pitch).min() >= -1e-6
    T = p.problem.sample_time
    k0, k3 = round(trailing.t_lift / T), round(trailing.t_land / T)
    swing = slice(k0, k3 + 1)
    assert np.abs(f.pitch[swing]).max() > np.radians(1.0)  # it does turn
    assert np.abs(np.diff(f.pitch[k0 : k0 + 40])).max() < np.radians(0.5)  # no 2 deg step
