"""Preview control of the ZMP on the cart-table model (paper §II, Fig. 1; Kajita et al.,
ICRA 2003, with Katayama's integral-type preview servo).

Cart-table with jerk input u, state x = [c, c', c''] of the CoG along one axis (eq. 1):
    x(k+1) = A x(k) + B u(k),   p(k) = C x(k),
    A = [[1, T, T²/2], [0, 1, T], [0, 0, 1]],  B = [T³/6, T²/2, T],  C = [1, 0, -zc/g].
Control law:
    u(k) = -Gi Σ_{i=0..k} (p(i) - p_ref(i)) - Gx x(k) - Σ_{j=1..NL} Gd(j) p_ref(k+j).

Index convention (tested): sample k of every output is the state x(k) *before* the
update at k, so output 0 is the initial state; the first preview sample is p_ref(k+1);
the integral includes the current error e(k). References are extended past their end
by their last value (the robot ends standing still). The integral starts "bumpless":
its initial value is the one that holds the initial state at rest for a reference that
stays at p_ref(0), so a robot that starts standing is not kicked by the truncation of
the preview sum (Gx[0] + Σ Gd is not exactly 0 for a finite NL).

The fast version exploits that the closed loop is linear and time-invariant: the
preview term is a correlation of p_ref with Gd (one ``np.convolve``), and the 4-state
closed loop (x plus the integral) is diagonalised, so each mode is a first-order
recursion run by ``scipy.signal.lfilter`` in C. No per-sample Python loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg
import scipy.signal

from planner.problem import Problem
from planner.robot.model import G


@dataclass(frozen=True, eq=False)  # identity hash: instances come from a cache
class PreviewGains:
    zc: float  # m, cart-table height
    T: float  # s, sample time
    g: float  # m/s²
    Qe: float  # weight on the ZMP error
    R: float  # weight on the jerk
    Gi: float  # integral gain
    Gx: np.ndarray  # state gain, shape (3,)
    Gd: np.ndarray  # preview gains Gd(1..NL), shape (NL,)

    @property
    def NL(self) -> int:
        return int(self.Gd.size)

    def system(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return cart_table(self.zc, self.T, self.g)


def cart_table(zc: float, T: float, g: float = G) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    A = np.array([[1.0, T, T * T / 2], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    B = np.array([T**3 / 6, T * T / 2, T])
    C = np.array([1.0, 0.0, -zc / g])
    return A, B, C


@lru_cache(maxsize=32)
def preview_gains(
    zc: float, T: float, Qe: float = 1.0, R: float = 1e-6, NL: int = 320, g: float = G
) -> PreviewGains:
    """Gains from the discrete algebraic Riccati equation of the augmented (integral) system.

    Augmented state [e(k); Δx(k)] (Katayama 1985): Ã = [[1, CA], [0, A]], B̃ = [CB; B],
    Q̃ = diag(Qe, 0, 0, 0). Gi and Gx are the LQR gains' parts; Gd(j) = -K (Ãcᵀ)^(j-1) P̃ Ĩ
    with K = (R + B̃ᵀP̃B̃)⁻¹ B̃ᵀ, Ĩ = [1, 0, 0, 0], so Gd(1) = -Gi. Cached per arguments.
    """
    if not (zc > 0 and T > 0 and Qe > 0 and R > 0 and NL >= 1 and g > 0):
        raise ValueError("preview gains need zc, T, Qe, R, g > 0 and NL >= 1")
    A, B, C = cart_table(zc, T, g)
    At = np.zeros((4, 4))
    At[0, 0] = 1.0
    At[0, 1:] = C @ A
    At[1:, 1:] = A
    Bt = np.concatenate([[C @ B], B]).reshape(4, 1)
    Qt = np.zeros((4, 4))
    Qt[0, 0] = Qe
    P = scipy.linalg.solve_discrete_are(At, Bt, Qt, np.array([[R]]))
    K = np.linalg.solve(R + Bt.T @ P @ Bt, Bt.T)  # (1, 4)
    gains = K @ P @ At
    Gi = float(gains[0, 0])
    Gx = gains[0, 1:].copy()
    Ac = At - Bt @ gains
    X = P[:, [0]]  # P̃ Ĩ
    Gd = np.empty(NL)
    for j in range(NL):  # sequential power of a 4x4 matrix: NL tiny products, once per key
        Gd[j] = -float((K @ X)[0, 0])
        X = Ac.T @ X
    Gx.setflags(write=False)
    Gd.setflags(write=False)
    return PreviewGains(zc=zc, T=T, g=g, Qe=Qe, R=R, Gi=Gi, Gx=Gx, Gd=Gd)


@dataclass(frozen=True)
class PreviewResult:
    x: np.ndarray  # m, CoG position per sample
    v: np.ndarray  # m/s
    a: np.ndarray  # m/s²
    zmp: np.ndarray  # m, cart-table ZMP C x(k)


def _preview_term(gains: PreviewGains, p_ref: np.ndarray) -> np.ndarray:
    """f(k) = Σ_{j=1..NL} Gd(j) p_ref(k+j), p_ref held at its last value past the end."""
    n, nl = p_ref.size, gains.NL
    padded = np.concatenate([p_ref[1:], np.full(nl, p_ref[-1])])
    return np.convolve(padded, gains.Gd[::-1], mode="valid")[:n]


@dataclass(frozen=True)
class _Modal:
    lam: np.ndarray  # closed-loop eigenvalues (4,)
    V: np.ndarray  # eigenvectors (4, 4)
    Vinv_B: np.ndarray  # modal input matrix for inputs [p_ref(k), f(k)]  (4, 2)
    Vinv: np.ndarray


@lru_cache(maxsize=32)
def _modal(gains: PreviewGains) -> _Modal | None:
    # Closed loop in s(k) = [x(k); w(k)], w(k) = Σ_{i<k} e(i):
    #   u = -Gi (w + C x - p_ref) - Gx x - f
    #   x(k+1) = (A - B(Gx + Gi C)) x - B Gi w + B Gi p_ref - B f
    #   w(k+1) = w + C x - p_ref
    A, B, C = gains.system()
    Acl = np.zeros((4, 4))
    Acl[:3, :3] = A - np.outer(B, gains.Gx + gains.Gi * C)
    Acl[:3, 3] = -B * gains.Gi
    Acl[3, :3] = C
    Acl[3, 3] = 1.0
    Bcl = np.zeros((4, 2))
    Bcl[:3, 0] = B * gains.Gi
    Bcl[:3, 1] = -B
    Bcl[3, 0] = -1.0
    lam, V = np.linalg.eig(Acl)
    if np.linalg.cond(V) > 1e9:  # (nearly) defective: modal form would lose accuracy
        return None
    Vinv = np.linalg.inv(V)
    return _Modal(lam=lam, V=V, Vinv_B=Vinv @ Bcl, Vinv=Vinv)


def _bumpless_integral(gains: PreviewGains, x0: np.ndarray, p0: float) -> float:
    # u(0) = 0 for x(0) = x0 and p_ref = p0 forever: Gi v(0) = -(Gx x0 + p0 Σ Gd).
    # Returned as w(0) = v(0) - e(0), the integral before the first error is added.
    _, _, C = cart_table(gains.zc, gains.T, gains.g)
    v0 = -(float(gains.Gx @ x0) + p0 * float(gains.Gd.sum())) / gains.Gi
    return v0 - (float(C @ x0) - p0)


def _initial(gains: PreviewGains, p_ref: np.ndarray, x0: np.ndarray | None) -> np.ndarray:
    s0 = np.zeros(4)
    s0[:3] = np.array([p_ref[0], 0.0, 0.0]) if x0 is None else np.asarray(x0, dtype=float)
    s0[3] = _bumpless_integral(gains, s0[:3], float(p_ref[0]))
    return s0


def preview(gains: PreviewGains, p_ref: np.ndarray, x0: np.ndarray | None = None) -> PreviewResult:
    """Run the preview servo over a whole reference at once (see the module docstring).

    ``x0`` is the initial CoG state [c, c', c''] (default: at rest over p_ref(0))."""
    p_ref = np.asarray(p_ref, dtype=float)
    if p_ref.ndim != 1 or p_ref.size < 2:
        raise ValueError("p_ref must be a 1-D array of at least 2 samples")
    s0 = _initial(gains, p_ref, x0)
    md = _modal(gains)
    if md is None:  # never seen for walking parameters; kept exact rather than fast
        return preview_loop(gains, p_ref, x0)
    f = _preview_term(gains, p_ref)
    g_in = md.Vinv_B @ np.vstack([p_ref, f])  # (4, n) modal inputs
    z0 = md.Vinv @ s0
    n = p_ref.size
    Z = np.empty((4, n), dtype=complex)
    Z[:, 0] = z0
    for i in range(4):  # four modes, each a C-level first-order recursion
        y, _ = scipy.signal.lfilter(
            [1.0], [1.0, -md.lam[i]], g_in[i, : n - 1], zi=[md.lam[i] * z0[i]]
        )
        Z[i, 1:] = y
    S = (md.V @ Z).real
    _, _, C = gains.system()
    return PreviewResult(x=S[0], v=S[1], a=S[2], zmp=C @ S[:3])


def preview_loop(
    gains: PreviewGains, p_ref: np.ndarray, x0: np.ndarray | None = None
) -> PreviewResult:
    """The textbook per-sample loop, the reference the fast version is tested against."""
    p_ref = np.asarray(p_ref, dtype=float)
    n, nl = p_ref.size, gains.NL
    A, B, C = gains.system()
    padded = np.concatenate([p_ref, np.full(nl, p_ref[-1])])
    s0 = _initial(gains, p_ref, x0)
    x = s0[:3].copy()
    out = np.empty((n, 3))
    err_sum = s0[3]
    for k in range(n):
        out[k] = x
        err_sum += C @ x - p_ref[k]
        u = -gains.Gi * err_sum - gains.Gx @ x - gains.Gd @ padded[k + 1 : k + 1 + nl]
        x = A @ x + B * u
    return PreviewResult(x=out[:, 0], v=out[:, 1], a=out[:, 2], zmp=out @ C)


def gains_for(problem: Problem) -> PreviewGains:
    """The preview gains of this robot's CoG height and the request's preview settings."""
    pv, T = problem.preview, problem.sample_time
    zc = round(problem.robot.com_height_nominal(), 6)
    return preview_gains(zc, T, Qe=pv.Qe, R=pv.R, NL=max(1, round(pv.horizon / T)))
