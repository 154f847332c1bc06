"""The second preview loop on ΔZMP (paper §III, Fig. 2; Kajita 2003).

ΔZMP = ZMP_ref − ZMP_multibody (the 7-link ZMP of :mod:`planner.robot.multibody`) through
the same preview controller as the first loop (:mod:`planner.chain.preview`), from rest,
gives ΔCoG, which is added to the first-loop hip motion before the legs are solved again.
"""

from __future__ import annotations

import numpy as np

from planner.chain.preview import PreviewGains, preview

EDGE = 6  # samples at each end where ΔZMP is held (see second_loop)


def second_loop(gains: PreviewGains, zmp_ref: np.ndarray, zmp_mb: np.ndarray) -> np.ndarray:
    """ΔCoG x (m) from ΔZMP = ZMP_ref − ZMP_multibody through the preview servo.

    The correction starts at rest, already at ΔZMP(0) (a standing robot's static offset
    is removed by a shift, not by a jerk of the servo)."""
    dz = np.asarray(zmp_ref, dtype=float) - np.asarray(zmp_mb, dtype=float)
    # The robot stands still at both ends; the few one-sided finite-difference samples
    # there carry round-off of the earlier loops' start, which the servo would chase.
    dz[:EDGE] = dz[EDGE]
    dz[-EDGE:] = dz[-EDGE - 1]
    return preview(gains, dz, np.array([dz[0], 0.0, 0.0])).x
