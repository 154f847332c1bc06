"""Pictures of a plan: the still figure (planner.answer.figures) and the animated GIF
(planner.answer.animation), drawn from the paper's plan document."""

from __future__ import annotations

import io
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from PIL import Image, ImageChops

from planner.answer.animation import frame_samples, render_gif, trunk_line
from planner.answer.figures import crossing_window, leg_outlines, render

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_still_figure_png_and_svg(paper_document) -> None:
    png = render(paper_document, "png")
    assert png[:8] == PNG_MAGIC
    with Image.open(io.BytesIO(png)) as im:
        assert im.size == (900, 720)  # 10 x 8 in at 90 dpi
    root = ET.fromstring(render(paper_document, "svg"))
    assert root.tag.endswith("svg")
    assert len(root.findall(".//{http://www.w3.org/2000/svg}path")) > 50
    with pytest.raises(ValueError):
        render(paper_document, "bmp")


def test_crossing_window_is_first_lift_off_to_second_touch_down(paper_document) -> None:
    over = {f["kind"]: f for f in paper_document["footholds"]}
    t0, t1 = crossing_window(paper_document)
    assert t0 == over["first_over"]["lift_off"]
    assert t1 == over["second_over"]["touch_down"]
    assert t0 < t1


def test_leg_outlines_start_at_the_joints(paper_document) -> None:
    tr = paper_document["trajectory"]
    k = 1700
    thigh, shank, foot = leg_outlines(paper_document, "right", k)
    hip = [tr["hip"]["x"][k], tr["hip"]["z"][k]]
    knee = [tr["right"]["knee"]["x"][k], tr["right"]["knee"]["z"][k]]
    np.testing.assert_allclose(thigh[0], hip, atol=1e-12)
    # The thigh outline is its axis; the document rounds positions to the micrometre.
    np.testing.assert_allclose(thigh[-1], knee, atol=2e-6)
    assert len(shank) == 8 and len(foot) == 5  # closed polygons: l1..l7 and the sole plate


def test_trunk_leans_back_for_positive_pitch() -> None:
    doc = {
        "trajectory": {"hip": {"x": [0.5, 0.5]}, "trunk_pitch": [0.0, 0.1]},
        "robot": {"links": {"trunk": {"com": [0.0, 0.3]}}},
    }
    doc["trajectory"]["hip"]["z"] = [0.6, 0.6]
    np.testing.assert_allclose(trunk_line(doc, 0), [[0.5, 0.6], [0.5, 1.2]])
    top = trunk_line(doc, 1)[1]
    np.testing.assert_allclose(top, [0.5 - 0.6 * np.sin(0.1), 0.6 + 0.6 * np.cos(0.1)])


def test_gif_animates_the_crossing_in_real_time(paper_document) -> None:
    start = time.perf_counter()
    gif = render_gif(paper_document, fps=10.0)
    elapsed = time.perf_counter() - start
    ks = frame_samples(paper_document, 10.0, 0.4)
    t = np.asarray(paper_document["trajectory"]["t"])
    t0, t1 = crossing_window(paper_document)
    assert t[ks[0]] == pytest.approx(t0 - 0.4, abs=0.01)
    assert t[ks[-1]] == pytest.approx(t1 + 0.4, abs=0.11)
    np.testing.assert_allclose(np.diff(t[ks]), 0.1, atol=0.006)
    assert gif[:6] == b"GIF89a"
    assert 20_000 < len(gif) < 1_000_000
    with Image.open(io.BytesIO(gif)) as im:
        assert im.n_frames == len(ks) >= 30
        assert im.info["duration"] == 100
        assert im.info["loop"] == 0
        im.seek(0)
        first = im.convert("RGB")
        im.seek(len(ks) // 2)
        middle = im.convert("RGB")
    assert ImageChops.difference(first, middle).getbbox() is not None  # the legs moved
    print(f"\nGIF of {len(ks)} frames in {elapsed:.2f} s")  # reported, not asserted


def test_gif_refuses_absurd_frame_rates(paper_document) -> None:
    for fps in (0.0, 100.0):
        with pytest.raises(ValueError):
            render_gif(paper_document, fps=fps)
