"""Preview control of the ZMP on the cart-table (planner.chain.preview).

Reference gains: Kajita et al., ICRA 2003, "Biped walking pattern generation by using preview
control of zero-moment point", integral-type servo (Katayama); the g = 9.81 row equals
jrl-walkgen's shipped ``PreviewControlParameters.ini``, for T = 0.005 s, zc = 0.814 m, Qe = 1,
R = 1e-6, NL = 320 (values gathered in the project's reference notes, copied below).

The gains are compared to the digits the table prints: |computed - printed| <= half a unit
of the last printed digit (e.g. 618.702 -> 5e-4, 72719.44 -> 5e-3, -5.0282 -> 5e-5), which is
a relative tolerance between 7e-8 (72719.44) and 3e-5 (177.01), 1e-6 to 1e-5 for most.

The index convention under test is the module docstring's: output k is the state x(k) before
the update at k, the first preview sample is p_ref(k+1), the integral includes e(k), the
reference is held at its last value past its end, and the integral starts "bumpless" (u(0) = 0
for the initial state and a reference that stays at p_ref(0)). The per-sample loop and the
hand-computed samples below are written here from those formulas, not taken from the module.
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.chain.preview import PreviewGains, preview, preview_gains, preview_loop

T = 0.005
ZC = 0.814

# (g, name, printed value) from the reference table
TABLE_981: list[tuple[str, str]] = [
    ("Gi", "618.702"),
    ("Gx0", "72719.44"),
    ("Gx1", "21549.60"),
    ("Gx2", "177.01"),
    ("Gd1", "-618.70"),
    ("Gd2", "-777.51"),
    ("Gd3", "-952.26"),
    ("Gd4", "-1082.28"),
    ("Gdmin", "-1181.39"),
    ("Gd320", "-5.0282"),
]
TABLE_98: list[tuple[str, str]] = [
    ("Gi", "618.556"),
    ("Gx0", "72738.07"),
    ("Gx1", "21565.61"),
    ("Gx2", "177.09"),
    ("Gd320", "-5.0411"),
]


def _entry(gains: PreviewGains, name: str) -> float:
    if name == "Gi":
        return gains.Gi
    if name.startswith("Gx"):
        return float(gains.Gx[int(name[2:])])
    if name == "Gdmin":
        return float(gains.Gd.min())
    return float(gains.Gd[int(name[2:]) - 1])  # Gd(j), j = 1..NL


def _half_unit(printed: str) -> float:
    decimals = len(printed.split(".")[1]) if "." in printed else 0
    return 0.5 * 10.0**-decimals


@pytest.mark.parametrize(
    ("g", "name", "printed"),
    [(9.81, n, p) for n, p in TABLE_981] + [(9.8, n, p) for n, p in TABLE_98],
)
def test_gains_match_reference_table(g: float, name: str, printed: str) -> None:
    gains = preview_gains(ZC, T, 1.0, 1e-6, 320, g)
    got = _entry(gains, name)
    err = abs(got - float(printed))
    rel = err / abs(float(printed))
    print(f"g={g} {name}: {got:.6f} vs {printed}  |err| {err:.2e}  rel {rel:.1e}")
    assert err <= _half_unit(printed) * (1 + 1e-9)


def test_gains_structure() -> None:
    gains = preview_gains(ZC, T, 1.0, 1e-6, 320, 9.81)
    assert gains.NL == 320 and gains.Gd.shape == (320,) and gains.Gx.shape == (3,)
    assert gains.Gd[0] == pytest.approx(-gains.Gi, rel=1e-12)  # Gd(1) = -Gi (Katayama)
    assert int(np.argmin(gains.Gd)) + 1 == 6  # min Gd at j = 6 (reference table)
    assert np.all(gains.Gd < 0)
    assert np.all(np.diff(gains.Gd[5:]) > 0)  # decays towards 0 past the minimum


def test_gains_bad_input() -> None:
    for kwargs in (
        {"zc": 0.0, "T": T},
        {"zc": -0.8, "T": T},
        {"zc": float("nan"), "T": T},
        {"zc": ZC, "T": 0.0},
        {"zc": ZC, "T": T, "R": 0.0},
        {"zc": ZC, "T": T, "Qe": -1.0},
        {"zc": ZC, "T": T, "NL": 0},
        {"zc": ZC, "T": T, "g": 0.0},
    ):
        with pytest.raises(ValueError):
            preview_gains(**kwargs)  # type: ignore[arg-type]


# An independent per-sample loop, written from the formulas -----------------------------
def _system(zc: float, g: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # Kajita 2003, eq. (5)-(6): jerk input cart-table
    A = np.array([[1.0, T, T**2 / 2], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    B = np.array([T**3 / 6, T**2 / 2, T])
    C = np.array([1.0, 0.0, -zc / g])
    return A, B, C


def _p(p_ref: np.ndarray, i: int) -> float:
    """p_ref(i), held at its last value past the end."""
    return float(p_ref[min(i, p_ref.size - 1)])


def _initial_integral(gains: PreviewGains, x0: np.ndarray, p0: float, C: np.ndarray) -> float:
    """Σ_{i<0} e(i) such that u(0) = 0 for x0 and a reference that stays at p0.

    u(0) = -Gi (w + e(0)) - Gx x0 - Σ_j Gd(j) p0 = 0, with e(0) = C x0 - p0."""
    e0 = float(C @ x0) - p0
    return -(float(gains.Gx @ x0) + p0 * float(np.sum(gains.Gd))) / gains.Gi - e0


def reference_loop(
    gains: PreviewGains, p_ref: np.ndarray, x0: np.ndarray | None = None
) -> np.ndarray:
    """States x(k) (n, 3), before the update at k."""
    A, B, C = _system(gains.zc, gains.g)
    x = np.array([p_ref[0], 0.0, 0.0]) if x0 is None else np.array(x0, dtype=float)
    w = _initial_integral(gains, x, float(p_ref[0]), C)
    out = np.empty((p_ref.size, 3))
    for k in range(p_ref.size):
        out[k] = x
        w += float(C @ x) - float(p_ref[k])  # the integral includes e(k)
        preview_sum = sum(gains.Gd[j - 1] * _p(p_ref, k + j) for j in range(1, gains.NL + 1))
        u = -gains.Gi * w - float(gains.Gx @ x) - preview_sum
        x = A @ x + B * u
    return out


def walking_reference(n: int = 2000) -> np.ndarray:
    """ZMP x for 8 steps of 0.2 m at 0.8 s per step (0.1 s double + 0.7 s single support),
    standing 2 s first; the ZMP moves linearly in double support, then sits on the stance foot;
    the feet close at 1.6 m. Built by hand (no planner code)."""
    t = np.arange(n) * T
    knots_t = [0.0, 2.0]
    knots_p = [0.0, 0.0]
    for i in range(8):
        t0 = 2.0 + 0.8 * i
        stance = 0.2 * i  # the foot that did not move in this step
        knots_t += [t0 + 0.1, t0 + 0.8]
        knots_p += [stance, stance]
    knots_t += [2.0 + 6.4 + 0.1, t[-1] + 1.0]
    knots_p += [1.6, 1.6]
    return np.interp(t, knots_t, knots_p) + 0.0153  # sole centre in front of the ankle


@pytest.fixture(scope="module")
def gains() -> PreviewGains:
    return preview_gains(ZC, T, 1.0, 1e-6, 320, 9.81)


@pytest.fixture(scope="module")
def walk_ref() -> np.ndarray:
    return walking_reference()


def test_walking_reference_shape(walk_ref: np.ndarray) -> None:
    assert walk_ref.size == 2000
    assert walk_ref[0] == pytest.approx(0.0153)
    assert walk_ref[-1] == pytest.approx(1.6153)
    assert walk_ref[round(2.5 / T)] == pytest.approx(0.0153)  # first single support
    assert walk_ref[round(3.3 / T)] == pytest.approx(0.2153)  # second single support


def test_fast_matches_textbook_loop_walking(gains: PreviewGains, walk_ref: np.ndarray) -> None:
    fast = preview(gains, walk_ref)
    loop = preview_loop(gains, walk_ref)
    diff = float(np.max(np.abs(fast.x - loop.x)))
    print(f"fast vs preview_loop, walking, max |dCoG| = {diff:.2e} m")
    assert diff < 1e-9
    np.testing.assert_allclose(fast.v, loop.v, rtol=0, atol=1e-8)
    np.testing.assert_allclose(fast.a, loop.a, rtol=0, atol=1e-6)
    np.testing.assert_allclose(fast.zmp, loop.zmp, rtol=0, atol=1e-8)
    # the CoG actually walks: it ends over the final ZMP and tracks the reference
    assert fast.x[-1] == pytest.approx(1.6153, abs=2e-3)
    assert float(np.max(np.abs(fast.zmp - walk_ref))) < 0.02


def test_fast_and_module_loop_match_independent_loop(gains: PreviewGains) -> None:
    rng = np.random.default_rng(7)
    p_ref = np.cumsum(rng.normal(0.0, 0.002, 400))  # a rough, non-walking reference
    x0 = np.array([0.01, -0.05, 0.3])
    ref = reference_loop(gains, p_ref, x0)
    loop = preview_loop(gains, p_ref, x0)
    fast = preview(gains, p_ref, x0)
    assert float(np.max(np.abs(loop.x - ref[:, 0]))) < 1e-12
    assert float(np.max(np.abs(fast.x - ref[:, 0]))) < 1e-9
    np.testing.assert_allclose(fast.v, ref[:, 1], rtol=0, atol=1e-8)
    np.testing.assert_allclose(fast.a, ref[:, 2], rtol=0, atol=1e-6)


def test_fast_matches_loop_nonzero_x0(gains: PreviewGains, walk_ref: np.ndarray) -> None:
    x0 = np.array([0.03, 0.2, -0.5])  # off the reference, moving, accelerating
    fast = preview(gains, walk_ref, x0)
    loop = preview_loop(gains, walk_ref, x0)
    diff = float(np.max(np.abs(fast.x - loop.x)))
    print(f"fast vs preview_loop, x0 = {x0.tolist()}, max |dCoG| = {diff:.2e} m")
    assert diff < 1e-9
    assert fast.x[0] == pytest.approx(0.03, abs=1e-14)
    assert (fast.v[0], fast.a[0]) == pytest.approx((0.2, -0.5), abs=1e-12)


def test_index_convention_first_samples_by_hand(gains: PreviewGains) -> None:
    # A short reference that changes every sample, so each convention gives other numbers.
    p = np.array([0.0, 0.004, 0.011, 0.020, 0.018, 0.030, 0.031, 0.025])
    x0 = np.array([0.002, 0.01, -0.1])
    A, B, C = _system(ZC, 9.81)
    Gi, Gx, Gd = gains.Gi, gains.Gx, gains.Gd
    NL = gains.NL

    def pv(k: int) -> float:  # Σ_{j=1..NL} Gd(j) p_ref(k+j), reference held past the end
        idx = np.minimum(np.arange(k + 1, k + NL + 1), p.size - 1)
        return float(Gd @ p[idx])

    # bumpless start: u(0) = 0 with p_ref == p(0) forever
    w = -(float(Gx @ x0) + p[0] * float(Gd.sum())) / Gi - (float(C @ x0) - p[0])
    x_0 = x0
    s0 = w + float(C @ x_0) - p[0]
    u0 = -Gi * s0 - float(Gx @ x_0) - pv(0)
    x_1 = A @ x_0 + B * u0
    s1 = s0 + float(C @ x_1) - p[1]
    u1 = -Gi * s1 - float(Gx @ x_1) - pv(1)
    x_2 = A @ x_1 + B * u1
    expected = np.stack([x_0, x_1, x_2])

    res = preview(gains, p, x0)
    got = np.stack([res.x[:3], res.v[:3], res.a[:3]], axis=1)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(res.zmp[:3], expected @ C, rtol=1e-9, atol=1e-13)

    # The test discriminates: the other usual conventions give different samples.
    # (a) first preview sample p_ref(k) instead of p_ref(k+1)
    u0a = -Gi * s0 - float(Gx @ x_0) - pv(-1)
    assert abs((A @ x_0 + B * u0a)[2] - x_1[2]) > 1e-6
    # (b) integral without the current error e(k)
    u0b = -Gi * w - float(Gx @ x_0) - pv(0)
    assert abs((A @ x_0 + B * u0b)[2] - x_1[2]) > 1e-6
    # (c) output after the update: sample 0 would be x(1), not x0
    assert abs(x_1[2] - x_0[2]) > 1e-6


def test_bumpless_start_u0_is_zero_for_constant_reference(gains: PreviewGains) -> None:
    # x0 off the reference: the first jerk is what the state feedback asks, the integral is not
    # kicked by the truncation of the preview sum (Gx[0] + Σ Gd != 0 for finite NL).
    p = np.full(50, 0.1)
    res = preview(gains, p)
    assert res.x[1] == pytest.approx(0.1, abs=1e-15)
    assert res.a[1] == pytest.approx(0.0, abs=1e-12)


def test_constant_reference_at_rest_stays_at_rest(gains: PreviewGains) -> None:
    for p0 in (0.0, 0.3, -1.2):
        p = np.full(3000, p0)
        for res in (preview(gains, p), preview_loop(gains, p)):
            assert float(np.max(np.abs(res.x - p0))) < 1e-12
            assert float(np.max(np.abs(res.v))) < 1e-12
            assert float(np.max(np.abs(res.a))) < 1e-10
            assert float(np.max(np.abs(res.zmp - p0))) < 1e-10


def test_step_reference_settles(gains: PreviewGains) -> None:
    # A 0.1 m step at 1 s: the CoG starts moving before it (preview) and settles on it.
    p = np.where(np.arange(1000) * T < 1.0, 0.0, 0.1)
    res = preview(gains, p)
    assert res.x[int(0.9 / T)] > 1e-3  # anticipation
    assert res.x[-1] == pytest.approx(0.1, abs=1e-5)
    assert res.zmp[-1] == pytest.approx(0.1, abs=1e-5)


def test_reference_held_past_its_end(gains: PreviewGains, walk_ref: np.ndarray) -> None:
    # Truncating the reference at N must not change samples < N by more than what the
    # preview sees past N: padding with the last value equals appending it explicitly.
    short = walk_ref[:1500]
    extended = np.concatenate([short, np.full(400, short[-1])])
    a = preview(gains, short).x
    b = preview(gains, extended).x[:1500]
    assert float(np.max(np.abs(a - b))) < 1e-9


def test_bad_reference_raises(gains: PreviewGains) -> None:
    with pytest.raises(ValueError):
        preview(gains, np.array([0.1]))
    with pytest.raises(ValueError):
        preview(gains, np.array([]))
    with pytest.raises(ValueError):
        preview(gains, np.zeros((10, 2)))
