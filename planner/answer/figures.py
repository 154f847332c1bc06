"""Pictures of a plan for people: the legs over the obstacle, and the ZMP/CoG courses.

Drawn from the plan document alone (what a client receives), with matplotlib's Agg
backend (no display). Stick figures of both legs every ``every`` seconds through the
crossing, over the obstacle and its safety boundary; and the ZMP reference, the multibody
ZMP after the first and the second preview loop, the CoG and the support region against
time (paper Fig. 3). A plan in 3-D (``plane``: "3d") adds the same courses in y with each
support sole's lateral extent, and a top view (x–y) of the ZMP's path and its reference
inside the soles at every foothold; a sagittal plan (or an old document without y) keeps
the two panels. Both are 900 x 720 px.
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


def is_3d(doc: dict[str, Any]) -> bool:
    """Whether the document is a plan in 3-D with its lateral fields (``plane``: "3d"; an old
    document without ``plane`` counts when it has them)."""
    if doc.get("plane") == "sagittal":
        return False
    tr = doc["trajectory"]
    return all(
        [
            "y" in tr["hip"],
            "y" in tr["cog"],
            tr.get("zmp_y") is not None,
            tr.get("zmp_ref_y") is not None,
            *("y" in tr[side]["ankle"] for side in ("left", "right")),
        ]
    )


def _lateral_model(doc: dict[str, Any]) -> dict[str, float]:
    """Half the hip width and the sole's inner and outer reach from the ankle, m."""
    robot, tr = doc["robot"], doc["trajectory"]
    width = robot.get("step_width") or abs(
        tr["left"]["ankle"]["y"][0] - tr["right"]["ankle"]["y"][0]
    )
    foot = robot["foot"]
    return {
        "hip_half": 0.5 * float(robot.get("hip_width") or width),
        "inner": float(foot.get("inner") or 0.25 * width),
        "outer": float(foot.get("outer") or 0.25 * width),
    }


def sole_y(doc: dict[str, Any], side: str, y: Any) -> tuple[Any, Any]:
    """The sole's lateral extent (low, high) with its ankle at ``y`` (a number or an array):
    the inner edge toward the walking line (y = 0)."""
    lat = _lateral_model(doc)
    if side == "left":
        return y - lat["inner"], y + lat["outer"]
    return y - lat["outer"], y + lat["inner"]


def foot_places(doc: dict[str, Any]) -> list[tuple[str, float, float]]:
    """(foot, x, y) of every place a sole stands: the initial stance, then each foothold."""
    tr = doc["trajectory"]
    places = [
        (side, float(tr[side]["ankle"]["x"][0]), float(tr[side]["ankle"]["y"][0]))
        for side in ("left", "right")
    ]
    t = tr["t"]
    dt = float(t[1] - t[0])
    for f in doc["footholds"]:
        k = min(max(round((f["touch_down"] - t[0]) / dt), 0), len(t) - 1)
        y = f.get("y", tr[f["foot"]]["ankle"]["y"][k])
        places.append((f["foot"], float(f["x"]), float(y)))
    return places


def front_lines(doc: dict[str, Any], k: int) -> dict[str, np.ndarray]:
    """The front view (y, z) of a plan in 3-D at sample k: each leg as hip joint – knee –
    ankle (``left``, ``right``: 3 x 2), the pelvis between the hip joints at hip.y ±
    hip_width / 2 (2 x 2), and each sole flat across its lateral extent at its height (the
    ankle's less the ankle height; 0 on the floor: ``left_sole``, ``right_sole``: 2 x 2)."""
    tr = doc["trajectory"]
    half = _lateral_model(doc)["hip_half"]
    hy, hz = float(tr["hip"]["y"][k]), float(tr["hip"]["z"][k])
    out = {"pelvis": np.array([[hy - half, hz], [hy + half, hz]])}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        leg = tr[side]
        knee = [leg["knee"]["y"][k], leg["knee"]["z"][k]]
        ankle = [float(leg["ankle"]["y"][k]), float(leg["ankle"]["z"][k])]
        out[side] = np.array([[hy + sign * half, hz], knee, ankle], dtype=float)
        z = max(0.0, ankle[1] - float(doc["robot"]["ankle_height"]))
        lo, hi = sole_y(doc, side, ankle[0])
        out[f"{side}_sole"] = np.array([[lo, z], [hi, z]])
    return out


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
    """The picture of a plan document, as PNG or SVG bytes (900 x 720 px)."""
    import matplotlib.pyplot as plt

    if fmt not in ("png", "svg"):
        raise ValueError("format must be png or svg")
    fig = figure(doc, every)
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=90)
    plt.close(fig)
    return buf.getvalue()


def figure(doc: dict[str, Any], every: float = 0.5) -> Any:
    """The matplotlib figure of :func:`render` (10 x 8 in); the caller closes it. Its axes'
    gids name the panels: ``legs`` and ``balance-x``, and for a plan in 3-D ``balance-y``
    and ``top-view``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(10, 8))
    cmap = plt.get_cmap("viridis")
    if is_3d(doc):
        grid = fig.add_gridspec(3, 2, height_ratios=[1.25, 1.0, 0.8])
        _legs_panel(fig.add_subplot(grid[0, :]), doc, every, cmap, compact=True)
        ax2 = fig.add_subplot(grid[1, 0])
        _balance_x_panel(ax2, doc, compact=True)
        _balance_y_panel(fig.add_subplot(grid[1, 1], sharex=ax2), doc)
        _top_view_panel(fig.add_subplot(grid[2, :]), doc)
    else:
        grid = fig.add_gridspec(2, 1, height_ratios=[1.2, 1.0])
        _legs_panel(fig.add_subplot(grid[0]), doc, every, cmap, compact=False)
        _balance_x_panel(fig.add_subplot(grid[1]), doc, compact=False)
    fig.tight_layout()
    return fig


def _legs_panel(ax: Any, doc: dict[str, Any], every: float, cmap: Any, compact: bool) -> None:
    tr = doc["trajectory"]
    t = np.asarray(tr["t"])
    ob = doc["request"]["obstacle"]
    t0, t1 = crossing_window(doc)
    x0, w, h = ob["distance"], ob["width"], ob["height"]
    ax.set_gid("legs")
    draw_obstacle(ax, doc)
    times = np.arange(t0, t1 + 1e-9, every)
    dt = float(t[1] - t[0])
    for i, tk in enumerate(times):
        k = round((tk - t[0]) / dt)
        col = cmap(i / max(len(times) - 1, 1))
        for side, style in (("left", "-"), ("right", "--")):
            for line in leg_outlines(doc, side, k):
                ax.plot(line[:, 0], line[:, 1], style, color=col, lw=1.0)
    ax.plot(tr["hip"]["x"], tr["hip"]["z"], color="grey", lw=0.8, label="hip")
    for side, mk in (("left", "b"), ("right", "g")):
        ax.plot(tr[side]["ankle"]["x"], tr[side]["ankle"]["z"], mk, lw=0.8, label=f"{side} ankle")
    ax.set_aspect("equal")
    ax.set_xlim(x0 - 0.8, x0 + w + 0.8)
    ax.set_ylim(-0.02, max(0.9, float(np.max(tr["hip"]["z"])) + 0.1))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    so = doc["step_over"]
    ax.set_title(
        f"step over {h:.2f} m x {w:.2f} m: straddle {so['step_length']:.3f} m, "
        f"hip {so['hip_height']:.3f} m (legs every {every:.2f} s, solid left, dashed right)",
        fontsize=10 if compact else None,
    )
    ax.legend(loc="upper left", fontsize=7)


def _balance_x_panel(ax: Any, doc: dict[str, Any], compact: bool) -> None:
    tr = doc["trajectory"]
    t = np.asarray(tr["t"])
    ax.set_gid("balance-x")
    ax.plot(t, tr["zmp_ref"], "k", lw=1.0, label="ZMP reference")
    ax.plot(t, tr["zmp_first_loop"], color="tab:red", lw=0.7, label="ZMP after loop 1")
    ax.plot(t, tr["zmp"], color="tab:blue", lw=1.0, label="ZMP (final)")
    ax.plot(t, tr["cog"]["x"], color="tab:green", lw=1.0, label="CoG x")
    lo, hi = _support(doc)
    ax.fill_between(t, lo, hi, color="grey", alpha=0.15, label="support region")
    lim = np.concatenate([np.asarray(tr["zmp"]), np.asarray(tr["zmp_ref"])])
    ax.set_ylim(float(lim.min()) - 0.15, float(lim.max()) + 0.15)
    d = doc["diagnostics"]
    errors = (
        f"max |ZMP − ref|: {1000 * d['max_zmp_error_first_loop']:.1f} mm after loop 1, "
        f"{1000 * d['max_zmp_error']:.1f} mm final"
    )
    if compact:
        ax.set_title(f"in x: {errors}", fontsize=9)
    else:
        ax.set_title(f"{errors}; min ZMP margin {1000 * d['min_zmp_margin']:.1f} mm")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("x (m)")
    ax.legend(loc="upper left", fontsize=6 if compact else 7)


def _balance_y_panel(ax: Any, doc: dict[str, Any]) -> None:
    """The lateral courses: ZMP reference, ZMP after each loop and CoG in y against time,
    over each support sole's lateral extent (the foot's colour while it bears weight)."""
    tr = doc["trajectory"]
    t = np.asarray(tr["t"])
    ax.set_gid("balance-y")
    for side, colour in (("left", "tab:blue"), ("right", "tab:orange")):
        y = np.asarray(tr[side]["ankle"]["y"], dtype=float)
        lo, hi = sole_y(doc, side, y)
        sup = np.asarray(tr[side]["support"], dtype=bool)
        ax.fill_between(t, lo, hi, where=sup, color=colour, alpha=0.15, lw=0, label=f"{side} sole")
    ax.plot(t, tr["zmp_ref_y"], "k", lw=1.0, label="ZMP reference y")
    if tr.get("zmp_first_loop_y") is not None:
        ax.plot(t, tr["zmp_first_loop_y"], color="tab:red", lw=0.7, label="ZMP y after loop 1")
    ax.plot(t, tr["zmp_y"], color="tab:blue", lw=1.0, label="ZMP y (final)")
    ax.plot(t, tr["cog"]["y"], color="tab:green", lw=1.0, label="CoG y")
    d = doc["diagnostics"]
    err = d.get("max_zmp_error_y")
    title = "in y" + (f": max |ZMP − ref| {1000 * err:.1f} mm final" if err is not None else "")
    ax.set_title(f"{title}; min ZMP margin (x, y) {1000 * d['min_zmp_margin']:.1f} mm", fontsize=9)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("y (m)")
    reach = max(
        float(np.max(np.abs(sole_y(doc, s, np.asarray(tr[s]["ankle"]["y"])))))
        for s in ("left", "right")
    )
    ax.set_ylim(-reach - 0.05, reach + 0.12)
    ax.legend(loc="upper left", fontsize=6, ncol=3)


def _top_view_panel(ax: Any, doc: dict[str, Any]) -> None:
    """From above (x forward, y to the robot's left, equal scale): the soles at every
    foothold, the obstacle, and the paths of the ZMP, its reference and the CoG."""
    from matplotlib.patches import Rectangle

    tr = doc["trajectory"]
    ob, mg = doc["request"]["obstacle"], doc["request"]["safety_margin"]
    foot = doc["robot"]["foot"]
    ax.set_gid("top-view")
    places = foot_places(doc)
    xs = [x for _, x, _ in places]
    ymax = max(abs(v) for side, _, y in places for v in sole_y(doc, side, y)) + 0.04
    span = (-ymax, ymax)
    ax.add_patch(
        Rectangle(
            (ob["distance"] - mg["horizontal"], span[0]),
            ob["width"] + 2 * mg["horizontal"],
            span[1] - span[0],
            color="orange",
            alpha=0.25,
            lw=0,
        )
    )
    ax.add_patch(
        Rectangle(
            (ob["distance"], span[0]),
            ob["width"],
            span[1] - span[0],
            color="firebrick",
            alpha=0.6,
            lw=0,
            label="obstacle",
        )
    )
    labelled: set[str] = set()
    for side, x, y in places:
        lo, hi = sole_y(doc, side, y)
        colour = "tab:blue" if side == "left" else "tab:orange"
        ax.add_patch(
            Rectangle(
                (x - foot["heel"], lo),
                foot["heel"] + foot["toe"],
                hi - lo,
                facecolor=colour,
                edgecolor=colour,
                alpha=0.25,
                lw=0.8,
                label=None if side in labelled else f"{side} sole",
            )
        )
        labelled.add(side)
    ax.plot(tr["cog"]["x"], tr["cog"]["y"], color="tab:green", lw=0.7, alpha=0.8, label="CoG")
    ax.plot(tr["zmp_ref"], tr["zmp_ref_y"], "k--", lw=0.9, label="ZMP reference")
    ax.plot(tr["zmp"], tr["zmp_y"], color="tab:blue", lw=1.0, label="ZMP (final)")
    ax.axhline(0.0, color="grey", lw=0.5, ls=":")
    ax.set_aspect("equal")
    ax.set_xlim(
        min(xs) - foot["heel"] - 0.05,
        max(max(xs), ob["distance"] + ob["width"]) + foot["toe"] + 0.05,
    )
    ax.set_ylim(*span)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(
        "top view: the ZMP's path inside the footprints (soles at every foothold)", fontsize=9
    )
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=6)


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
