"""The frontal cart-table (planner.chain.lateral, issue 27 groundwork): the feet and soles
beside the walking line, the lateral ZMP reference (under the stance sole's centre in
single support, a ramp across each double support, from and to midway standing), and the
lateral preview against a textbook cart-table written here from Kajita et al. 2003."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PAPER_REQUEST

import planner.api as api
from planner.chain.delta import check_feasibility
from planner.chain.footholds import gait_for, sample_times, support
from planner.chain.lateral import (
    LOOP_ALLOWANCE,
    ankle_y,
    apart,
    lateral_motion,
    lateral_support,
    lateral_zmp_reference,
    leg_offsets,
    sole_y,
    swing_inset,
)
from planner.chain.preview import gains_for
from planner.problem import other
from planner.robot.frontal import Frontal, hrp2_frontal


@pytest.fixture(scope="module")
def paper():
    p = api._problem(api.parse_request(PAPER_REQUEST))
    gait = gait_for(p, check_feasibility(p))
    return p, gait, sample_times(gait.t_end, p.sample_time)


def test_hrp2s_soles_span_the_published_width() -> None:
    f = hrp2_frontal()
    assert sole_y("left", f) == pytest.approx((0.026, 0.164))
    assert sole_y("right", f) == pytest.approx((-0.164, -0.026))
    f0 = hrp2_frontal()
    # an ankle nearer the sole's inner edge
    lop = Frontal(0.12, 0.19, 0.05, 0.08, f0.hip_yaw, f0.hip_roll, f0.ankle_roll)
    assert sole_y("left", lop) == pytest.approx((0.045, 0.175))
    assert sole_y("right", lop) == pytest.approx((-0.175, -0.045))


def test_the_reference_sits_under_the_stance_sole_and_ramps_in_double_support(paper) -> None:
    p, gait, t = paper
    f = hrp2_frontal()
    ref = lateral_zmp_reference(gait, f, t)
    assert ref[0] == 0.0 and ref[-1] == 0.0  # standing, midway between the feet
    for s in gait.steps:
        lo, hi = sole_y(other(s.foot), f)
        mid = 0.5 * (s.t_lift + s.t_land)
        k = round(mid / p.sample_time)
        assert ref[k] == pytest.approx(0.5 * (lo + hi))  # single support: the sole's centre
        a, b = s.t_lift - s.double, s.t_lift
        ka, kb = int(np.ceil(a / p.sample_time - 1e-9)), int(np.floor(b / p.sample_time + 1e-9))
        seg = ref[ka : kb + 1]
        if seg.size > 2:  # linear across the double support
            np.testing.assert_allclose(np.diff(seg, 2), 0.0, atol=1e-12)


def test_the_support_is_the_stance_sole_or_both(paper) -> None:
    _, gait, t = paper
    f = hrp2_frontal()
    lo, hi = lateral_support(gait, f, t)
    s = gait.steps[0]  # the first step: its swing foot is up mid-swing
    k = int(np.searchsorted(t, 0.5 * (s.t_lift + s.t_land)))
    assert (lo[k], hi[k]) == pytest.approx(sole_y(other(s.foot), f))
    assert (lo[0], hi[0]) == pytest.approx((-0.164, 0.164))  # standing on both


def _textbook(gains, p_ref: np.ndarray) -> np.ndarray:
    """Kajita et al. 2003 eq. (3)-(6): the cart-table's state update and the preview law,
    one sample at a time, from rest over p_ref[0] with the integral that holds it there."""
    T = gains.T
    A = np.array([[1.0, T, T * T / 2], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    B = np.array([T**3 / 6, T * T / 2, T])
    C = np.array([1.0, 0.0, -gains.zc / gains.g])
    x = np.array([p_ref[0], 0.0, 0.0])
    # bumpless start: the integral whose law holds x at rest (u = 0) for p_ref[0] held
    e = -(gains.Gx @ x + gains.Gd.sum() * p_ref[0]) / gains.Gi - (C @ x - p_ref[0])
    padded = np.concatenate([p_ref, np.full(gains.NL, p_ref[-1])])
    out = np.empty(p_ref.size)
    for k in range(p_ref.size):
        out[k] = C @ x
        e += C @ x - p_ref[k]
        u = -gains.Gi * e - gains.Gx @ x - gains.Gd @ padded[k + 1 : k + 1 + gains.NL]
        x = A @ x + B * u
    return out


def test_the_lateral_preview_is_the_textbook_cart_table(paper) -> None:
    p, gait, t = paper
    gains = gains_for(p)
    m = lateral_motion(gains, gait, hrp2_frontal(), t)
    np.testing.assert_allclose(m.zmp, _textbook(gains, m.zmp_ref), atol=1e-9)
    # The cart-table follows the 0.19 m jump of the crossing's 40 ms double support
    # within 2 mm (bench/lateral.py), and keeps its ZMP 6.7 cm inside the soles.
    assert m.max_error < 0.0025
    assert m.margin.min() > 0.06
    assert 0.085 < m.sway < 0.095  # over the stance foot in the 2 s single supports


def test_each_legs_lateral_offset_is_its_hip_to_its_ankle_on_the_cart_table(paper) -> None:
    # what the chain plans the legs' sagittal reach with (issue 27 item 4)
    p, gait, t = paper
    f, gains = hrp2_frontal(), gains_for(p)
    off = leg_offsets(gains, gait, f, t)
    standing = t < 0.3  # the preview moves the pelvis well before the first step
    # standing: hips at ±0.06 m, ankles at ±0.095 m
    assert np.allclose(off["left"][standing], 0.035 + LOOP_ALLOWANCE, atol=1e-4)
    assert np.allclose(off["right"][standing], 0.035 + LOOP_ALLOWANCE, atol=1e-4)
    s = gait.steps[0]  # the right foot swings: the pelvis is over the left sole
    mid = np.abs(t - 0.5 * (s.t_lift + s.t_land)) < 1e-9
    # the swing leg's hip is inside, its ankle 4 cm nearer the walking line than standing
    assert 0.05 + LOOP_ALLOWANCE < off[s.foot][mid] < 0.09 + LOOP_ALLOWANCE
    assert off[other(s.foot)][mid] < off[s.foot][mid] - 0.02


def test_the_swing_ankle_moves_inward_and_its_sole_stays_clear_of_the_other(paper) -> None:
    _, gait, t = paper
    f = hrp2_frontal()
    assert swing_inset(f) == pytest.approx(0.04)  # the inner edges 5.2 cm apart standing
    y = {side: ankle_y(f, side, support(gait, side, t)) for side in ("left", "right")}
    for side in ("left", "right"):
        on = support(gait, side, t)
        assert np.array_equal(y[side][on], np.full(on.sum(), f.foot_y(side)))
    s = gait.steps[0]
    k = int(np.argmin(np.abs(t - 0.5 * (s.t_lift + s.t_land))))
    assert y[s.foot][k] == pytest.approx(f.foot_y(s.foot) + 0.04, abs=1e-4)  # the right foot
    # smooth: zero velocity where it lifts and lands; the soles' edges never nearer than 1 cm
    # (the bump's steepest slope: 3.44 per unit of swing, at s = 0.28)
    swing = (t >= s.t_lift - 1e-9) & (t <= s.t_land + 1e-9)
    step = np.abs(np.diff(y[s.foot][swing]))
    airborne = float((~support(gait, s.foot, t))[swing].sum() + 1) * (t[1] - t[0])
    assert step.max() < 0.04 * 3.45 * (t[1] - t[0]) / airborne
    assert step[0] < 1e-6 and step[-1] < 1e-6
    gap = (y["left"] - f.inner) - (y["right"] + f.inner)
    assert gap.min() == pytest.approx(0.052 - 0.04, abs=1e-4)


def test_apart_is_zero_beside_the_other_sole_and_never_above_the_plain_measure() -> None:
    f_heel, f_toe, T = 0.1, 0.12, 0.005
    t = np.arange(0.0, 2.0, T)
    dx = 0.8 * (t - 1.0)  # a swing foot passing the other at t = 1 s, 0.8 m/s
    a = apart(dx, f_heel, f_toe, T)
    plain = np.clip((np.abs(dx) - f_heel - f_toe - 0.01) / 0.05, 0.0, 1.0)
    assert (a <= plain + 1e-12).all()
    assert a[np.abs(dx) < f_heel + f_toe + 0.01].max() == 0.0  # the soles could overlap
    assert a[0] == pytest.approx(1.0) and a[-1] == pytest.approx(1.0)
    # in or out over 0.3 s at least, however fast the foot passes
    assert np.abs(np.diff(a)).max() < 2.1 * T / 0.3


def test_crossing_swings_go_under_the_hip_and_normal_ones_keep_the_inset(plan_3d) -> None:
    p, f = plan_3d, plan_3d.problem.robot.frontal
    for s in p.gait.steps:
        k = (p.t > s.t_lift) & (p.t < s.t_land)
        inward = np.abs(p.lateral.ankles[s.foot][k, 1] - f.foot_y(s.foot)).max()
        if s.kind in ("first_over", "second_over"):  # 2 s swings, the feet far apart in x
            assert inward > 0.08, (s.kind, inward)
        else:
            assert inward == pytest.approx(swing_inset(f), abs=1e-3), (s.kind, inward)
