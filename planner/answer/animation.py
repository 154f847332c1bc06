"""The step-over as an animated GIF: both legs and the trunk over the obstacle, frame by frame.

Drawn from the plan document alone, like :mod:`planner.answer.figures` (the same leg outlines, the
same obstacle and safety boundary), with matplotlib's Agg backend; the frames are assembled
by Pillow (matplotlib's own image dependency). Only the crossing (the first leg's lift-off to
the second leg's touch-down over the obstacle, with a little before and after) is animated,
in real time at ``fps`` frames per second: the approach steps are ordinary walking, and
animating the whole ~15 s plan would triple the file and the render time. A plan in 3-D
(``plane``: "3d") gets a small front view (y–z) beside it: the legs hip joint – knee – ankle,
the pelvis, the soles, the CoG and the ZMP's y (648 x 360 px; a sagittal plan 504 x 360).
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from planner.answer.figures import (
    crossing_window,
    draw_obstacle,
    front_lines,
    is_3d,
    leg_outlines,
    sole_y,
)

# Colours shared with the browser viewer (app/viewer.html): left leg blue, right leg orange.
LEFT, RIGHT, TRUNK = "#1f77b4", "#d9600c", "#444444"


def frame_samples(doc: dict[str, Any], fps: float, pad: float) -> np.ndarray:
    """Sample indices of the frames: the crossing window grown by ``pad`` s, every 1/fps s."""
    t = np.asarray(doc["trajectory"]["t"], dtype=float)
    t0, t1 = crossing_window(doc)
    t0, t1 = max(t0 - pad, float(t[0])), min(t1 + pad, float(t[-1]))
    dt = float(t[1] - t[0])
    times = np.arange(t0, t1 + 1e-9, 1.0 / fps)
    return np.unique(np.clip(np.round((times - t[0]) / dt).astype(int), 0, len(t) - 1))


def trunk_line(doc: dict[str, Any], k: int) -> np.ndarray:
    """The trunk drawn as a stick from the hip, twice its CoM height long, tilted by the trunk
    pitch (positive leans back, i.e. the top moves towards -x)."""
    tr = doc["trajectory"]
    hip = np.array([tr["hip"]["x"][k], tr["hip"]["z"][k]])
    length = 2.0 * float(doc["robot"]["links"]["trunk"]["com"][1])
    phi = float(tr["trunk_pitch"][k])
    return np.vstack([hip, hip + length * np.array([-np.sin(phi), np.cos(phi)])])


def render_gif(doc: dict[str, Any], fps: float = 10.0, pad: float = 0.4, dpi: int = 72) -> bytes:
    """The animated GIF of a plan document's crossing (real time, looping)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    if not 1.0 <= fps <= 30.0:
        raise ValueError("fps must be between 1 and 30")
    tr = doc["trajectory"]
    ob = doc["request"]["obstacle"]
    ks = frame_samples(doc, fps, pad)
    lateral = is_3d(doc)
    if lateral:
        fig, (ax, front) = plt.subplots(
            1, 2, figsize=(9, 5), dpi=dpi, gridspec_kw={"width_ratios": [7, 2]}
        )
    else:
        fig, ax = plt.subplots(figsize=(7, 5), dpi=dpi)
        front = None
    draw_obstacle(ax, doc)
    ax.axhline(0.0, color="black", lw=0.8)
    x0, w = ob["distance"], ob["width"]
    ax.set_aspect("equal")
    ax.set_xlim(x0 - 0.9, x0 + w + 0.9)
    top = float(np.max(tr["hip"]["z"])) + 2.0 * float(doc["robot"]["links"]["trunk"]["com"][1])
    ax.set_ylim(-0.03, top + 0.05)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.legend(loc="upper left", fontsize=7)
    so = doc["step_over"]
    ax.set_title(
        f"step over {ob['height']:.2f} m x {w:.2f} m (first leg {so['first_leg']}): "
        "left leg blue, right orange",
        fontsize=9,
    )
    # One set of artists moved from frame to frame: re-creating them per frame costs more
    # than the drawing itself.
    legs = {
        side: [ax.plot([], [], color=c, lw=lw)[0] for lw in (1.6, 1.2, 1.2)]
        for side, c in (("left", LEFT), ("right", RIGHT))
    }
    (trunk,) = ax.plot([], [], color=TRUNK, lw=4.0, solid_capstyle="round")
    clock = ax.text(0.99, 0.97, "", transform=ax.transAxes, ha="right", va="top", fontsize=9)
    moving = [(ax, a) for a in (*legs["left"], *legs["right"], trunk, clock)]
    front_artists = _front_axes(front, doc, top) if front is not None else {}
    moving += [(front, a) for a in front_artists.values()]
    fig.tight_layout()
    # Blitting: the axes, obstacle and labels are drawn once; each frame restores that
    # background and draws only the moving artists (about 10x faster than a full redraw).
    for _, a in moving:
        a.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)  # type: ignore[attr-defined]
    frames: list[Any] = []
    for k in ks:
        for side, lines in legs.items():
            for line, pts in zip(lines, leg_outlines(doc, side, int(k)), strict=True):
                line.set_data(pts[:, 0], pts[:, 1])
        pts = trunk_line(doc, int(k))
        trunk.set_data(pts[:, 0], pts[:, 1])
        clock.set_text(f"t = {float(tr['t'][k]):.2f} s")
        if front_artists:
            _front_frame(front_artists, doc, int(k))
        canvas.restore_region(background)  # type: ignore[attr-defined]
        for owner, a in moving:
            owner.draw_artist(a)
        rgb = np.asarray(canvas.buffer_rgba())[:, :, :3]  # type: ignore[attr-defined]
        frames.append(Image.fromarray(rgb))
    plt.close(fig)
    # One palette for every frame (taken from the first): no colour flicker between frames.
    first = frames[0].quantize(colors=64)
    rest = [f.quantize(palette=first) for f in frames[1:]]
    buf = io.BytesIO()
    first.save(
        buf,
        format="GIF",
        save_all=True,
        append_images=rest,
        duration=round(1000.0 / fps),
        loop=0,
        optimize=False,
    )
    return buf.getvalue()


def _front_axes(ax: Any, doc: dict[str, Any], top: float) -> dict[str, Any]:
    """The front view's fixed parts (floor, obstacle height, limits) and its moving artists."""
    tr = doc["trajectory"]
    ob, mg = doc["request"]["obstacle"], doc["request"]["safety_margin"]
    reach = max(
        float(np.max(np.abs(sole_y(doc, side, np.asarray(tr[side]["ankle"]["y"])))))
        for side in ("left", "right")
    )
    ax.axhspan(0.0, ob["height"], color="firebrick", alpha=0.12, lw=0)
    ax.axhline(ob["height"] + mg["vertical"], color="orange", lw=0.8, ls="--")
    ax.axhline(0.0, color="black", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlim(-reach - 0.05, reach + 0.05)
    ax.set_ylim(-0.05, min(top, max(float(np.max(tr["cog"]["z"])), 0.5) + 0.08))
    ax.set_xlabel("y (m)")
    ax.set_title("front view", fontsize=9)
    ax.tick_params(labelsize=7)
    artists = {}
    for side, c in (("left", LEFT), ("right", RIGHT)):
        artists[side] = ax.plot([], [], color=c, lw=1.6, marker="o", ms=2.5)[0]
        artists[f"{side}_sole"] = ax.plot([], [], color=c, lw=3.0, solid_capstyle="butt")[0]
    artists["pelvis"] = ax.plot([], [], color=TRUNK, lw=3.0)[0]
    artists["cog"] = ax.plot([], [], "o", color="#8e44ad", ms=5)[0]
    artists["zmp"] = ax.plot([], [], "^", color="#1b5fa8", ms=5)[0]
    return artists


def _front_frame(artists: dict[str, Any], doc: dict[str, Any], k: int) -> None:
    tr = doc["trajectory"]
    for name, pts in front_lines(doc, k).items():
        artists[name].set_data(pts[:, 0], pts[:, 1])
    artists["cog"].set_data([tr["cog"]["y"][k]], [tr["cog"]["z"][k]])
    artists["zmp"].set_data([tr["zmp_y"][k]], [-0.025])
