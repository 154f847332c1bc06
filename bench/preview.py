"""Benchmark: the fast preview servo against the textbook per-sample loop.

2000 samples (10 s at 5 ms) of a walking ZMP reference along x: 2 s standing, 8 steps of
0.2 m at 0.8 s per step (0.1 s double support), then standing at 1.6 m. HRP-2 gains
(zc = 0.814 m, Qe = 1, R = 1e-6, NL = 320). Both versions run in the same process, several
repetitions each; the medians are printed, and the LAST line is ``speedup: X`` (loop median
divided by fast median, one decimal).

Run: ``python bench/preview.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

from planner.chain.preview import preview, preview_gains, preview_loop

T = 0.005
N = 2000


def walking_reference(n: int = N) -> np.ndarray:
    t = np.arange(n) * T
    knots_t, knots_p = [0.0, 2.0], [0.0, 0.0]
    for i in range(8):
        t0 = 2.0 + 0.8 * i
        knots_t += [t0 + 0.1, t0 + 0.8]
        knots_p += [0.2 * i, 0.2 * i]
    knots_t += [8.5, t[-1] + 1.0]
    knots_p += [1.6, 1.6]
    return np.interp(t, knots_t, knots_p) + 0.0153


def median_ms(fn: Callable[[], object], repeat: int) -> float:
    fn()  # warm-up (caches, first-call overheads)
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(samples)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=21, help="timed repetitions per version")
    args = ap.parse_args()
    gains = preview_gains(0.814, T, 1.0, 1e-6, 320)
    p_ref = walking_reference()
    fast = preview(gains, p_ref)
    loop = preview_loop(gains, p_ref)
    diff = float(np.max(np.abs(fast.x - loop.x)))
    t_fast = median_ms(lambda: preview(gains, p_ref), args.repeat)
    t_loop = median_ms(lambda: preview_loop(gains, p_ref), max(5, args.repeat // 3))
    print(f"samples: {p_ref.size} ({p_ref.size * T:.1f} s at {T * 1e3:.0f} ms), NL = {gains.NL}")
    print(f"max |CoG fast - CoG loop|: {diff:.2e} m")
    print(f"preview() median: {t_fast:.3f} ms")
    print(f"preview_loop() median: {t_loop:.3f} ms")
    print(f"speedup: {t_loop / t_fast:.1f}")


if __name__ == "__main__":
    main()
