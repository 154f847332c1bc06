"""Pictures of a plan: the still figure (planner.answer.figures) and the animated GIF
(planner.answer.animation), drawn from the paper's plan document: in 3-D (the default) with
the lateral panels and the GIF's front view, and as a sagittal plan (asked for, or an old
document without y) without them."""

from __future__ import annotations

import copy
import io
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from PIL import Image, ImageChops

from planner.answer.animation import frame_samples, render_gif, trunk_line
from planner.answer.figures import (
    crossing_window,
    figure,
    foot_places,
    front_lines,
    is_3d,
    leg_outlines,
    render,
    sole_y,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SVG = "{http://www.w3.org/2000/svg}"
LATERAL_PANELS = {"legs", "balance-x", "balance-y", "top-view"}


@pytest.fixture(scope="module")
def sagittal_document(executable_document):
    """The paper's case planned in the sagittal plane alone (plane: sagittal)."""
    return executable_document


def _old_document(doc: dict) -> dict:
    """A document as the planner gave them before the 3-D plans: no plane, no y anywhere."""
    old = copy.deepcopy(doc)
    old.pop("plane", None)
    tr = old["trajectory"]
    for key in ("zmp_ref_y", "zmp_first_loop_y", "zmp_y"):
        tr.pop(key, None)
    for point in (
        tr["hip"],
        tr["cog"],
        *(tr[s][p] for s in ("left", "right") for p in ("knee", "ankle")),
    ):
        point.pop("y", None)
    for f in old["footholds"]:
        f.pop("y", None)
    return old


def _panels(doc: dict) -> tuple[set[str], object]:
    import matplotlib.pyplot as plt

    fig = figure(doc)
    gids = {ax.get_gid() for ax in fig.axes}
    axes = {ax.get_gid(): ax for ax in fig.axes}
    plt.close(fig)
    return gids, axes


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


def test_a_3d_plans_figure_adds_the_lateral_panels(document_3d) -> None:
    """A plan in 3-D: the legs and the x courses, plus the y courses over the soles' lateral
    extents and a top view of the ZMP's path inside the footprints; still 900 x 720 px."""
    doc = document_3d
    assert doc["plane"] == "3d" and is_3d(doc)
    gids, axes = _panels(doc)
    assert gids == LATERAL_PANELS
    tr = doc["trajectory"]
    # The y panel: the document's lateral ZMP and reference, against t.
    lines = {line.get_label(): line for line in axes["balance-y"].get_lines()}
    np.testing.assert_allclose(lines["ZMP y (final)"].get_ydata(), tr["zmp_y"])
    np.testing.assert_allclose(lines["ZMP reference y"].get_ydata(), tr["zmp_ref_y"])
    np.testing.assert_allclose(lines["ZMP reference y"].get_xdata(), tr["t"])
    # The top view: the ZMP's path in (x, y), and one sole rectangle per place a foot stands
    # (the initial stance and every foothold), across the sole's heel-toe and inner-outer.
    top = axes["top-view"]
    lines = {line.get_label(): line for line in top.get_lines()}
    np.testing.assert_allclose(lines["ZMP (final)"].get_xdata(), tr["zmp"])
    np.testing.assert_allclose(lines["ZMP (final)"].get_ydata(), tr["zmp_y"])
    places = foot_places(doc)
    assert len(places) == len(doc["footholds"]) + 2
    foot = doc["robot"]["foot"]
    soles = [p for p in top.patches if p.get_width() == pytest.approx(foot["heel"] + foot["toe"])]
    assert len(soles) == len(places)
    for patch, (side, x, y) in zip(soles, places, strict=True):
        lo, hi = sole_y(doc, side, y)
        assert patch.get_x() == pytest.approx(x - foot["heel"])
        assert (patch.get_y(), patch.get_y() + patch.get_height()) == pytest.approx((lo, hi))
    left = [p for p in places if p[0] == "left"]
    assert left[0][2] == pytest.approx(doc["robot"]["step_width"] / 2)
    assert sole_y(doc, "left", left[0][2]) == pytest.approx(
        (left[0][2] - foot["inner"], left[0][2] + foot["outer"])
    )
    png = render(doc, "png")
    with Image.open(io.BytesIO(png)) as im:
        assert im.size == (900, 720)  # the same size as a sagittal plan's
    root = ET.fromstring(render(doc, "svg"))
    ids = {g.get("id") for g in root.iter(f"{SVG}g")}
    assert LATERAL_PANELS <= ids


def test_a_sagittal_plan_and_an_old_document_keep_the_two_panels(
    sagittal_document, document_3d
) -> None:
    for doc in (sagittal_document, _old_document(document_3d)):
        assert not is_3d(doc)
        gids, _ = _panels(doc)
        assert gids == {"legs", "balance-x"}
        with Image.open(io.BytesIO(render(doc, "png"))) as im:
            assert im.size == (900, 720)
        root = ET.fromstring(render(doc, "svg"))
        ids = {g.get("id") for g in root.iter(f"{SVG}g")}
        assert {"legs", "balance-x"} <= ids and not {"balance-y", "top-view"} & ids
    assert sagittal_document["plane"] == "sagittal"


def test_front_lines_are_the_documents_3d_points(document_3d) -> None:
    doc = document_3d
    tr, robot = doc["trajectory"], doc["robot"]
    k = 1400  # 7.0 s: the right leg swings over the obstacle, the left stands
    front = front_lines(doc, k)
    hy, hz = tr["hip"]["y"][k], tr["hip"]["z"][k]
    half = robot["hip_width"] / 2
    np.testing.assert_allclose(front["pelvis"], [[hy - half, hz], [hy + half, hz]])
    for side, sign in (("left", 1), ("right", -1)):
        leg = tr[side]
        np.testing.assert_allclose(
            front[side],
            [
                [hy + sign * half, hz],
                [leg["knee"]["y"][k], leg["knee"]["z"][k]],
                [leg["ankle"]["y"][k], leg["ankle"]["z"][k]],
            ],
        )
    y = tr["left"]["ankle"]["y"][k]
    assert tr["left"]["support"][k]
    np.testing.assert_allclose(
        front["left_sole"], [[y - robot["foot"]["inner"], 0.0], [y + robot["foot"]["outer"], 0.0]]
    )
    assert not tr["right"]["support"][k]
    assert front["right_sole"][0, 1] > 0.05  # in the air, over the obstacle
    assert front["right_sole"][1, 0] < 0 < front["left_sole"][0, 0]  # right sole right of left


def test_gif_of_a_3d_plan_has_a_front_view(document_3d, sagittal_document) -> None:
    sizes = {}
    for name, doc in (("3d", document_3d), ("sagittal", sagittal_document)):
        gif = render_gif(doc, fps=5.0)
        with Image.open(io.BytesIO(gif)) as im:
            sizes[name] = im.size
            assert im.n_frames == len(frame_samples(doc, 5.0, 0.4))
            if name == "3d":
                # The front view (the right 2/9 of the frame) changes between frames.
                im.seek(0)
                first = im.convert("RGB")
                im.seek(im.n_frames // 2)
                middle = im.convert("RGB")
                box = (round(0.78 * im.size[0]), 0, im.size[0], im.size[1])
                assert ImageChops.difference(first.crop(box), middle.crop(box)).getbbox()
    assert sizes == {"3d": (648, 360), "sagittal": (504, 360)}
