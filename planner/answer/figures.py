"""Pictures of a plan for people: the legs over the obstacle, and the ZMP/CoG courses.

Drawn from the plan document alone (what a client receives), with matplotlib's Agg
backend (no display). Two panels: stick figures of both legs every ``every`` seconds
through the crossing, over the obstacle and its safety boundary; and the ZMP reference,
the multibody ZMP after the first and the second preview loop, the CoG and the support
region against time (paper Fig. 3).
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np


def leg_outlines(doc: dict[str, Any], side: str, k: int) -> list[np.ndarray]:
    """World outlines of one leg at sample k (thigh, shank, foot), from the document's joint
    positions; also used by :mod:`planner.answer.animation`."""
    tr = doc["trajectory"]
    ol = doc["robot"]["outlines"]
    hip = np.array([tr["hip"]["x"][k], tr["hip"]["z"][k]])
    knee = np.array([tr[side]["knee"]["x"][k], tr[side]["knee"]["z"][k]])
    ankle = np.array([tr[side]["ankle"]["x"][k], tr[side]["ankle"]["z"][k]])
    lines = []
    for origin, tip, poly in ((hip, knee, ol["thigh"]), (knee, ankle, ol["shank"])):
        d = tip - origin
        phi = np.arctan2(d[0], -d[1])  # link angle: 0 pointing down, counter-clockwise
        lines.append(_place(origin, phi, poly))
    lines.append(_place(ankle, float(tr[side]["foot_pitch"][k]), ol["foot"]))
    return lines


def crossing_window(doc: dict[str, Any]) -> tuple[float, float]:
    """From the first leg's lift-off to the second leg's touch-down over the obstacle, s
    (the whole plan when the footholds name no crossing)."""
    t = doc["trajectory"]["t"]
    over = [f for f in doc["footholds"] if f.get("kind") in ("first_over", "second_over")]
    t0 = over[0]["lift_off"] if over else t[0]
    t1 = over[-1]["touch_down"] if over else t[-1]
    return float(t0), float(t1)


def draw_obstacle(ax: Any, doc: dict[str, Any]) -> None:
    """The obstacle and its safety boundary (the obstacle grown by the margins) on ``ax``."""
    from matplotlib.patches import Rectangle

    req = doc["request"]
    ob, mg = req["obstacle"], req["safety_margin"]
    x0, w, h = ob["distance"], ob["width"], ob["height"]
    ax.add_patch(
        Rectangle(
            (x0 - mg["horizontal"], 0),
            w + 2 * mg["horizontal"],
            h + mg["vertical"],
            color="orange",
            alpha=0.25,
            label="safety boundary",
        )
    )
    ax.add_patch(Rectangle((x0, 0), w, h, color="firebrick", alpha=0.6, label="obstacle"))


def _place(origin: np.ndarray, phi: float, poly: list[list[float]]) -> np.ndarray:
    p = np.asarray(poly, dtype=float)
    if len(p) > 2:
        p = np.vstack([p, p[:1]])
    c, s = np.cos(phi), np.sin(phi)
    return origin + p @ np.array([[c, s], [-s, c]])


def render(doc: dict[str, Any], fmt: str = "png", every: float = 0.5) -> bytes:
    """The two-panel picture of a plan document, as PNG or SVG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if fmt not in ("png", "svg"):
        raise ValueError("format must be png or svg")
    tr = doc["trajectory"]
    t = np.asarray(tr["t"])
    ob = doc["request"]["obstacle"]
    t0, t1 = crossing_window(doc)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 8), gridspec_kw={"height_ratios": [1.2, 1]})
    x0, w, h = ob["distance"], ob["width"], ob["height"]
    draw_obstacle(ax1, doc)
    times = np.arange(t0, t1 + 1e-9, every)
    cmap = plt.get_cmap("viridis")
    dt = float(t[1] - t[0])
    for i, tk in enumerate(times):
        k = round((tk - t[0]) / dt)
        col = cmap(i / max(len(times) - 1, 1))
        for side, style in (("left", "-"), ("right", "--")):
            for line in leg_outlines(doc, side, k):
                ax1.plot(line[:, 0], line[:, 1], style, color=col, lw=1.0)
    ax1.plot(tr["hip"]["x"], tr["hip"]["z"], color="grey", lw=0.8, label="hip")
    for side, mk in (("left", "b"), ("right", "g")):
        ax1.plot(tr[side]["ankle"]["x"], tr[side]["ankle"]["z"], mk, lw=0.8, label=f"{side} ankle")
    ax1.set_aspect("equal")
    ax1.set_xlim(x0 - 0.8, x0 + w + 0.8)
    ax1.set_ylim(-0.02, max(0.9, float(np.max(tr["hip"]["z"])) + 0.1))
    ax1.set_xlabel("x (m)")
    ax1.set_ylabel("z (m)")
    so = doc["step_over"]
    ax1.set_title(
        f"step over {h:.2f} m x {w:.2f} m: straddle {so['step_length']:.3f} m, "
        f"hip {so['hip_height']:.3f} m (legs every {every:.2f} s, solid left, dashed right)"
    )
    ax1.legend(loc="upper left", fontsize=7)
    ax2.plot(t, tr["zmp_ref"], "k", lw=1.0, label="ZMP reference")
    ax2.plot(t, tr["zmp_first_loop"], color="tab:red", lw=0.7, label="ZMP after loop 1")
    ax2.plot(t, tr["zmp"], color="tab:blue", lw=1.0, label="ZMP (final)")
    ax2.plot(t, tr["cog"]["x"], color="tab:green", lw=1.0, label="CoG x")
    lo, hi = _support(doc)
    ax2.fill_between(t, lo, hi, color="grey", alpha=0.15, label="support region")
    lim = np.concatenate([np.asarray(tr["zmp"]), np.asarray(tr["zmp_ref"])])
    ax2.set_ylim(float(lim.min()) - 0.15, float(lim.max()) + 0.15)
    d = doc["diagnostics"]
    ax2.set_title(
        f"max |ZMP − ref|: {1000 * d['max_zmp_error_first_loop']:.1f} mm after loop 1, "
        f"{1000 * d['max_zmp_error']:.1f} mm final; min ZMP margin "
        f"{1000 * d['min_zmp_margin']:.1f} mm"
    )
    ax2.set_xlabel("t (s)")
    ax2.set_ylabel("x (m)")
    ax2.legend(loc="upper left", fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=90)
    plt.close(fig)
    return buf.getvalue()


def _support(doc: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    tr, foot = doc["trajectory"], doc["robot"]["foot"]
    lo = np.full(len(tr["t"]), np.inf)
    hi = np.full(len(tr["t"]), -np.inf)
    for side in ("left", "right"):
        x = np.asarray(tr[side]["ankle"]["x"])
        sup = np.asarray(tr[side]["support"], dtype=bool)
        lo = np.where(sup, np.minimum(lo, x - foot["heel"]), lo)
        hi = np.where(sup, np.maximum(hi, x + foot["toe"]), hi)
    return lo, hi
