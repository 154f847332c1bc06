"""The whole chain on the paper's case (planner.pipeline.run via planner.plan; paper §IV.D).

Obstacle 0.20 m high, 0.05 m wide (Verrelst et al., Fig. 3), 3 cm margins (the 2006
planner's), 1.0 m ahead; one plan for the session (``paper_plan`` in conftest.py).

The plan document is checked against the contract (shared/contract.md, copied here where
needed) and its properties are recomputed from the document's own numbers with the
geometry below, independent of the planner's collision and kinematics modules:
- every 5 ms sample: no leg outline (thigh, shank l1..l7, foot, both legs) inside the
  safety boundary (the obstacle grown by the margins);
- support feet flat (foot_pitch 0), not sliding, sole on the floor (ankle z = 0.105 m);
- the multibody ZMP inside the support region (the stance sole, or both soles' hull);
- knees bent at least q_min = 15 deg = 0.2618 rad (2006 feasibility check);
- joint angles hip = φ_trunk − φ_thigh, knee = φ_thigh − φ_shank, ankle = φ_shank − φ_foot;
- the robot ends standing past the obstacle.
The check functions are shared with test_properties.py.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

import planner
from planner.errors import Problem

SAMPLE_TIME = 0.005  # s, the contract's default
Q_MIN = 0.2618  # rad, 15 deg: HRP-2's knee minimum flexion (reference/hrp2.md)
ROUND = 1e-6  # the document's numbers are rounded to 6 decimals
SIDES = ("left", "right")
JOINTS = ("left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle")
LATERAL_JOINTS = tuple(
    f"{s}_{j}" for s in ("left", "right") for j in ("hip_yaw", "hip_roll", "ankle_roll")
)


# independent planar geometry ----------------------------------------------------------
def link_angle(frm_x, frm_z, to_x, to_z):
    """Absolute (ccw) angle of a link pointing from one joint to the next (0 = down)."""
    return np.arctan2(to_x - frm_x, -(to_z - frm_z))


def wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def world_outline(ox, oz, phi, pts):
    """Outline points (N, n, 2) of a link at origins (N,), angles (N,)."""
    pts = np.asarray(pts, dtype=float)
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    x = ox[:, None] + c * pts[None, :, 0] - s * pts[None, :, 1]
    z = oz[:, None] + s * pts[None, :, 0] + c * pts[None, :, 1]
    return np.stack([x, z], axis=-1)


def outline_segments(pts):
    """(p, q) of a polyline of 2 points or a closed polygon of >= 3, shape (N, nseg, 2)."""
    if pts.shape[1] == 2:
        return pts[:, :1], pts[:, 1:]
    return pts, np.roll(pts, -1, axis=1)


def clip_inside(p, q, x0, x1, z0, z1):
    """Liang-Barsky: parameter interval [t0, t1] of each segment within the rectangle."""
    d = q - p
    t0 = np.zeros(p.shape[:-1])
    t1 = np.ones(p.shape[:-1])
    for axis, lo, hi in ((0, x0, x1), (1, z0, z1)):
        dd, pp = d[..., axis], p[..., axis]
        par = np.abs(dd) < 1e-15
        with np.errstate(divide="ignore", invalid="ignore"):
            ta, tb = (lo - pp) / dd, (hi - pp) / dd
        inside = (pp >= lo) & (pp <= hi)
        t0 = np.maximum(t0, np.where(par, np.where(inside, 0.0, 2.0), np.minimum(ta, tb)))
        t1 = np.minimum(t1, np.where(par, np.where(inside, 1.0, -1.0), np.maximum(ta, tb)))
    return t0, t1


def point_rect_distance(pt, x0, x1, z0, z1):
    dx = np.maximum(np.maximum(x0 - pt[..., 0], pt[..., 0] - x1), 0.0)
    dz = np.maximum(np.maximum(z0 - pt[..., 1], pt[..., 1] - z1), 0.0)
    return np.hypot(dx, dz)


def point_segment_distance(c, p, q):
    d = q - p
    t = np.clip(((c - p) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-300), 0.0, 1.0)
    e = p + t[..., None] * d - c
    return np.hypot(e[..., 0], e[..., 1])


def segment_rect_distance(p, q, x0, x1, z0, z1):
    t0, t1 = clip_inside(p, q, x0, x1, z0, z1)
    d = np.minimum(point_rect_distance(p, x0, x1, z0, z1), point_rect_distance(q, x0, x1, z0, z1))
    for corner in ((x0, z0), (x0, z1), (x1, z1), (x1, z0)):
        d = np.minimum(d, point_segment_distance(np.asarray(corner), p, q))
    return np.where(t0 <= t1, 0.0, d)


def leg_links(doc, side):
    """World outline segments of one leg per sample: {link: (p, q)} and the link angles."""
    tr, robot = doc["trajectory"], doc["robot"]
    hx, hz = np.asarray(tr["hip"]["x"]), np.asarray(tr["hip"]["z"])
    leg = tr[side]
    kx, kz = np.asarray(leg["knee"]["x"]), np.asarray(leg["knee"]["z"])
    ax, az = np.asarray(leg["ankle"]["x"]), np.asarray(leg["ankle"]["z"])
    th = link_angle(hx, hz, kx, kz)
    sh = link_angle(kx, kz, ax, az)
    ft = np.asarray(leg["foot_pitch"])
    o = robot["outlines"]
    segs = {
        "thigh": outline_segments(world_outline(hx, hz, th, o["thigh"])),
        "shank": outline_segments(world_outline(kx, kz, sh, o["shank"])),
        "foot": outline_segments(world_outline(ax, az, ft, o["foot"])),
    }
    return segs, {"thigh": th, "shank": sh, "foot": ft}


def boundary_of(doc):
    ob, mg = doc["request"]["obstacle"], doc["request"]["safety_margin"]
    x0 = ob["distance"] - mg["horizontal"]
    x1 = ob["distance"] + ob["width"] + mg["horizontal"]
    return x0, x1, ob["height"] + mg["vertical"]


def support_region(doc):
    tr, foot = doc["trajectory"], doc["robot"]["foot"]
    n = len(tr["t"])
    lo, hi = np.full(n, np.inf), np.full(n, -np.inf)
    for side in SIDES:
        sup = np.asarray(tr[side]["support"], dtype=bool)
        ax = np.asarray(tr[side]["ankle"]["x"])
        lo = np.where(sup, np.minimum(lo, ax - foot["heel"]), lo)
        hi = np.where(sup, np.maximum(hi, ax + foot["toe"]), hi)
    return lo, hi


# checks shared with test_properties.py ------------------------------------------------
def check_contract_fields(doc, request, refined: bool = False):
    for k in ("feasible", "robot", "request", "step_over", "footholds", "trajectory"):
        assert k in doc, k
    assert {"diagnostics", "refinement"} <= doc.keys()
    assert doc["feasible"] is True
    r = doc["robot"]
    for k in (
        "name",
        "thigh_length",
        "shank_length",
        "ankle_height",
        "hip_height_nominal",
        "knee_min",
    ):
        assert isinstance(r[k], str if k == "name" else float), k
    assert set(r["foot"]) >= {"heel", "toe"}
    for link in ("trunk", "thigh", "shank", "foot"):
        assert set(r["links"][link]) >= {"mass", "com", "inertia"}
        assert len(r["links"][link]["com"]) == 2
    assert set(r["outlines"]) >= {"thigh", "shank", "foot"}
    assert r["name"] != "hrp2" or len(r["outlines"]["shank"]) == 7  # l1..l7 (HRP-2)
    rq = doc["request"]
    for k in ("obstacle", "safety_margin", "robot", "first_leg", "sample_time", "refine"):
        assert k in rq, k
    assert rq["obstacle"] == request["obstacle"]
    assert rq["first_leg"] == request.get("first_leg", "right")
    assert rq["sample_time"] == request.get("sample_time", SAMPLE_TIME)
    assert set(rq["refine"]) >= {"enabled", "max_wall_time"}
    so = doc["step_over"]
    for k in ("first_leg", "step_length", "hip_height", "rear_ankle_x", "front_ankle_x"):
        assert k in so, k
    assert so["first_leg"] == rq["first_leg"]
    assert so["front_ankle_x"] - so["rear_ankle_x"] == pytest.approx(so["step_length"], abs=2e-6)
    assert len(doc["footholds"]) >= 5
    for f in doc["footholds"]:
        assert f["foot"] in SIDES
        for k in ("x", "lift_off", "touch_down"):
            assert isinstance(f[k], float) and math.isfinite(f[k]), k
        assert f["lift_off"] < f["touch_down"]
    lifts = [f["lift_off"] for f in doc["footholds"]]
    assert lifts == sorted(lifts)
    tr = doc["trajectory"]
    n = len(tr["t"])
    arrays = [tr[k] for k in ("t", "zmp_ref", "zmp_first_loop", "zmp", "trunk_pitch")]
    arrays += [tr["cog"]["x"], tr["cog"]["z"], tr["hip"]["x"], tr["hip"]["z"]]
    for side in SIDES:
        leg = tr[side]
        arrays += [leg["knee"]["x"], leg["knee"]["z"], leg["ankle"]["x"], leg["ankle"]["z"]]
        arrays += [leg["foot_pitch"], leg["support"]]
    three = doc["plane"] == "3d"  # the yaw and roll joints too, and y everywhere
    assert set(tr["joints"]) == set(JOINTS) | (set(LATERAL_JOINTS) if three else set())
    arrays += [tr["joints"][j] for j in JOINTS]
    assert len(arrays) == 27
    if three:
        arrays += [tr["joints"][j] for j in LATERAL_JOINTS]
        arrays += [tr[k] for k in ("zmp_ref_y", "zmp_first_loop_y", "zmp_y")]
        arrays += [tr["cog"]["y"], tr["hip"]["y"]]
        arrays += [tr[s][p]["y"] for s in SIDES for p in ("knee", "ankle")]
    for a in arrays:
        assert len(a) == n
        assert np.all(np.isfinite(np.asarray(a, dtype=float)))
    d = doc["diagnostics"]
    for k in (
        "min_clearance",
        "min_zmp_margin",
        "max_zmp_error_first_loop",
        "max_zmp_error",
        "min_knee_angle",
    ):
        assert isinstance(d[k], float) and math.isfinite(d[k]), k
    assert isinstance(d["hip_height_raised"], bool)
    assert isinstance(d["adapter_corrections"], int)
    assert set(d["timings_ms"]) >= {"feasibility", "preview", "total"}
    assert all(v >= 0 for v in d["timings_ms"].values())
    asked = bool(request.get("refine", {}).get("enabled"))
    if not (refined or asked):
        assert doc["refinement"]["status"] == "not_requested"
    elif asked:
        assert doc["refinement"]["status"] != "not_requested"
    # the document is JSON (numpy arrays encoded), without NaN or infinity
    back = json.loads(planner.dumps(doc))
    assert back["trajectory"]["t"][:3] == pytest.approx(list(tr["t"][:3]))


def check_time(doc):
    t = np.asarray(doc["trajectory"]["t"])
    T = doc["request"]["sample_time"]
    assert t[0] == 0.0
    np.testing.assert_allclose(np.diff(t), T, atol=2 * ROUND)
    # each foothold's times are samples
    for f in doc["footholds"]:
        for k in ("lift_off", "touch_down"):
            assert f[k] / T == pytest.approx(round(f[k] / T), abs=1e-6)


def hip_joint_3d(doc, side):
    """(3, n) m: a 3-D plan's hip joint, ±hip_width/2 beside the published pelvis centre."""
    hip = np.stack([np.asarray(doc["trajectory"]["hip"][a], float) for a in "xyz"])
    hip[1] += (0.5 if side == "left" else -0.5) * doc["robot"]["hip_width"]
    return hip


def check_link_lengths(doc):
    """The thigh and shank keep their lengths: in 3-D (plane "3d") from the hip joint at
    ±hip_width/2 beside the pelvis centre, in the sagittal plane in x-z."""
    tr, r = doc["trajectory"], doc["robot"]
    three = doc["plane"] == "3d"

    def point(p: dict) -> np.ndarray:
        return np.stack([np.asarray(p[a], float) for a in ("x", "y", "z") if three or a != "y"])

    for side in SIDES:
        hip = hip_joint_3d(doc, side) if three else point(tr["hip"])
        knee, ankle = point(tr[side]["knee"]), point(tr[side]["ankle"])
        thigh = np.linalg.norm(knee - hip, axis=0)
        shank = np.linalg.norm(ankle - knee, axis=0)
        np.testing.assert_allclose(thigh, r["thigh_length"], atol=1e-5)
        np.testing.assert_allclose(shank, r["shank_length"], atol=1e-5)


def check_clearance(doc):
    """No leg outline inside the safety boundary (with the documents' rounding as slack),
    and the reported min_clearance is the distance of the legs to the obstacle itself."""
    x0, x1, top = boundary_of(doc)
    ob = doc["request"]["obstacle"]
    e = 1e-5
    dmin = np.inf
    for side in SIDES:
        segs, _ = leg_links(doc, side)
        for link, (p, q) in segs.items():
            t0, t1 = clip_inside(p, q, x0 + e, x1 - e, e, top - e)
            inside = (t0 <= t1).any(axis=-1)
            k = np.flatnonzero(inside)
            assert k.size == 0, (
                f"{side} {link} inside the safety boundary at t = {doc['trajectory']['t'][k[0]]}"
            )
            d = segment_rect_distance(
                p, q, ob["distance"], ob["distance"] + ob["width"], 0.0, ob["height"]
            )
            dmin = min(dmin, float(d.min()))
    mg = doc["request"]["safety_margin"]
    assert dmin >= min(mg["horizontal"], mg["vertical"]) - e
    return dmin


def check_min_clearance_reported(doc):
    """diagnostics.min_clearance is the smallest leg-to-obstacle distance (contract)."""
    assert doc["diagnostics"]["min_clearance"] == pytest.approx(check_clearance(doc), abs=1e-5)


def support_runs(sup):
    """(start, stop) index ranges where ``sup`` is True."""
    s = np.concatenate([[False], sup, [False]]).astype(int)
    d = np.diff(s)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def check_support_feet(doc):
    tr, r = doc["trajectory"], doc["robot"]
    t = np.asarray(tr["t"])
    for side in SIDES:
        leg = tr[side]
        sup = np.asarray(leg["support"], dtype=bool)
        ax, az = np.asarray(leg["ankle"]["x"]), np.asarray(leg["ankle"]["z"])
        pitch = np.asarray(leg["foot_pitch"])
        assert np.all(np.abs(pitch[sup]) <= ROUND), f"{side} support foot not flat"
        np.testing.assert_allclose(az[sup], r["ankle_height"], atol=ROUND)
        for a, b in support_runs(sup):
            assert np.ptp(ax[a:b]) <= 2 * ROUND, f"{side} foot slides at t = {t[a]}..{t[b - 1]}"
        # support is exactly "not between one of this foot's lift-offs and touch-downs"
        # (the samples at lift-off and touch-down themselves may go either way: the foot is
        # at rest on the floor there, and the step times are sums of floats)
        swing = np.zeros(t.shape, dtype=bool)
        edge = np.zeros(t.shape, dtype=bool)
        for f in doc["footholds"]:
            if f["foot"] == side:
                swing |= (t > f["lift_off"] + 1e-6) & (t < f["touch_down"] - 1e-6)
                edge |= (np.abs(t - f["lift_off"]) < 1e-6) | (np.abs(t - f["touch_down"]) < 1e-6)
                k0, k1 = round(f["lift_off"] / SAMPLE_TIME), round(f["touch_down"] / SAMPLE_TIME)
                assert ax[k1] == pytest.approx(f["x"], abs=2 * ROUND)
                if "from_x" in f:
                    assert ax[k0] == pytest.approx(f["from_x"], abs=2 * ROUND)
        np.testing.assert_array_equal(sup[~edge], ~swing[~edge])
    both_up = ~np.asarray(tr["left"]["support"]) & ~np.asarray(tr["right"]["support"])
    assert not both_up.any(), "no flight phase"


def check_zmp(doc):
    tr = doc["trajectory"]
    lo, hi = support_region(doc)
    zmp = np.asarray(tr["zmp"])
    margin = np.minimum(zmp - lo, hi - zmp)
    k = int(np.argmin(margin))
    assert margin[k] >= -ROUND, f"ZMP {margin[k]:.4f} m outside the support at t = {tr['t'][k]}"
    d = doc["diagnostics"]
    three = doc["plane"] == "3d"  # min_zmp_margin is then the 2-D one (check_zmp_2d)
    key = "min_zmp_margin_x" if three else "min_zmp_margin"
    assert d[key] == pytest.approx(float(margin.min()), abs=1e-5)
    if three:
        check_zmp_2d(doc)
    zref = np.asarray(tr["zmp_ref"])
    e1 = float(np.abs(np.asarray(tr["zmp_first_loop"]) - zref).max())
    e2 = float(np.abs(zmp - zref).max())
    assert d["max_zmp_error_first_loop"] == pytest.approx(e1, abs=1e-5)
    assert d["max_zmp_error"] == pytest.approx(e2, abs=1e-5)
    # the reference itself stays on the support (centre of the stance sole, rolling)
    assert np.all(zref >= lo - ROUND) and np.all(zref <= hi + ROUND)
    return e1, e2


def check_zmp_2d(doc):
    """In 3-D, the ZMP (x, y) inside the support polygon at every sample: the stance sole's
    rectangle, or (double support) inside the Delaunay triangulation of both soles' corners
    (their convex hull; the planner measures it with scipy's ConvexHull)."""
    from scipy.spatial import Delaunay

    tr, r = doc["trajectory"], doc["robot"]
    heel, toe, inner, outer = (r["foot"][k] for k in ("heel", "toe", "inner", "outer"))
    zx, zy = np.asarray(tr["zmp"]), np.asarray(tr["zmp_y"])
    sup = {s: np.asarray(tr[s]["support"], bool) for s in SIDES}

    def corners(side, k):
        ax, ay = tr[side]["ankle"]["x"][k], tr[side]["ankle"]["y"][k]
        y0, y1 = (ay - inner, ay + outer) if side == "left" else (ay - outer, ay + inner)
        return [(ax - heel, y0), (ax + toe, y0), (ax + toe, y1), (ax - heel, y1)]

    for k in range(0, zx.size, 5):  # every 25 ms (the planner checks every sample)
        on = [s for s in SIDES if sup[s][k]]
        pts = np.array([c for s in on for c in corners(s, k)])
        if len(on) == 1:
            inside = pts[:, 0].min() - ROUND <= zx[k] <= pts[:, 0].max() + ROUND
            inside &= pts[:, 1].min() - ROUND <= zy[k] <= pts[:, 1].max() + ROUND
        else:
            inside = Delaunay(pts).find_simplex([[zx[k], zy[k]]], tol=ROUND)[0] >= 0
        assert inside, f"ZMP ({zx[k]:.3f}, {zy[k]:.3f}) outside the soles at t = {tr['t'][k]}"


def check_knees_and_joints(doc):
    if doc["plane"] == "3d":
        return check_knees_3d(doc)
    tr = doc["trajectory"]
    trunk = np.asarray(tr["trunk_pitch"])
    kmin = np.inf
    for side in SIDES:
        _, ang = leg_links(doc, side)
        knee = wrap(ang["thigh"] - ang["shank"])
        kmin = min(kmin, float(knee.min()))
        j = tr["joints"]
        np.testing.assert_allclose(wrap(j[f"{side}_hip"] - (trunk - ang["thigh"])), 0.0, atol=5e-5)
        np.testing.assert_allclose(wrap(j[f"{side}_knee"] - knee), 0.0, atol=5e-5)
        np.testing.assert_allclose(
            wrap(j[f"{side}_ankle"] - (ang["shank"] - ang["foot"])), 0.0, atol=5e-5
        )
    assert kmin >= Q_MIN - 1e-5
    assert kmin >= doc["robot"]["knee_min"] - 1e-5
    assert doc["diagnostics"]["min_knee_angle"] == pytest.approx(kmin, abs=1e-4)
    return kmin


def check_knees_3d(doc):
    """In 3-D the knee is the angle between thigh and shank (a pitch joint, in the leg's
    plane): from the published hip joint, knee and ankle; the other joints' forward
    kinematics is tests/test_frontal_checks.py's."""
    tr = doc["trajectory"]
    kmin = np.inf
    for side in SIDES:
        hip = hip_joint_3d(doc, side)
        knee = np.stack([np.asarray(tr[side]["knee"][a], float) for a in "xyz"])
        ankle = np.stack([np.asarray(tr[side]["ankle"][a], float) for a in "xyz"])
        u, v = knee - hip, ankle - knee
        cos = (u * v).sum(0) / np.linalg.norm(u, axis=0) / np.linalg.norm(v, axis=0)
        bend = np.arccos(np.clip(cos, -1.0, 1.0))
        np.testing.assert_allclose(np.abs(tr["joints"][f"{side}_knee"]), bend, atol=5e-5)
        kmin = min(kmin, float(bend.min()))
    assert kmin >= doc["robot"]["knee_min"] - 1e-5
    lat = doc["diagnostics"]["lateral"]
    assert lat["min_knee_angle_3d"] == pytest.approx(kmin, abs=1e-4)
    return kmin


def check_feet_above_floor(doc):
    """No point of either foot outline below the floor (z < 0) at any sample."""
    tr = doc["trajectory"]
    foot = np.asarray(doc["robot"]["outlines"]["foot"])
    for side in SIDES:
        az, pitch = np.asarray(tr[side]["ankle"]["z"]), np.asarray(tr[side]["foot_pitch"])
        c, s = np.cos(pitch)[:, None], np.sin(pitch)[:, None]
        low = (az[:, None] + s * foot[None, :, 0] + c * foot[None, :, 1]).min(axis=1)
        k = int(np.argmin(low))
        assert low[k] >= -1e-5, (
            f"{side} foot {-low[k] * 1e3:.1f} mm below the floor at t = {tr['t'][k]}"
        )


def check_joint_limits(doc):
    """Every joint angle within the robot model's pitch limits (the document's robot)."""
    tr, lim = doc["trajectory"], doc["robot"]["joint_limits"]
    names = JOINTS + (LATERAL_JOINTS if doc["plane"] == "3d" else ())
    for j in names:
        side, name = j.split("_", 1)
        lo, hi = lim[name]
        if side == "right" and name in ("hip_yaw", "hip_roll", "ankle_roll"):
            lo, hi = -hi, -lo  # given for the left leg, the right one mirrored
        v = np.asarray(tr["joints"][j])
        k = int(np.argmax(np.maximum(lo - v, v - hi)))
        assert lo - 1e-6 <= v[k] <= hi + 1e-6, (
            f"{j} = {math.degrees(v[k]):.1f} deg at t = {tr['t'][k]}, limits "
            f"[{math.degrees(lo):.0f}, {math.degrees(hi):.0f}] deg"
        )


def check_second_loop_ratio(doc):
    """The second preview loop cancels most of the first loop's multibody ZMP error (at
    least 5x, as for ordinary walking in test_walking.py; Kajita 2003)."""
    e1, e2 = check_zmp(doc)
    assert 5 * e2 <= e1, f"first loop {e1 * 1e3:.1f} mm, final {e2 * 1e3:.1f} mm"


def check_ends_standing_past(doc):
    tr, r = doc["trajectory"], doc["robot"]
    _, x1, _ = boundary_of(doc)
    T = doc["request"]["sample_time"]
    n_rest = round(0.25 / T)  # the last quarter second (the gait ends standing 1.5 s)
    ax = {s: np.asarray(tr[s]["ankle"]["x"]) for s in SIDES}
    for s in SIDES:
        assert ax[s][-1] - r["foot"]["heel"] > x1, f"{s} heel not past the safety boundary"
        assert np.all(np.asarray(tr[s]["support"])[-n_rest:])
        assert np.ptp(ax[s][-n_rest:]) <= 2 * ROUND
    # side by side
    assert ax["left"][-1] == pytest.approx(ax["right"][-1], abs=2 * ROUND)
    for key in ("x", "z"):
        h = np.asarray(tr["hip"][key])[-n_rest:]
        assert np.abs(np.diff(h)).max() / T < 2e-3, f"hip {key} still moving at the end"
    lo, hi = ax["left"][-1] - r["foot"]["heel"], ax["left"][-1] + r["foot"]["toe"]
    zmp, cog = tr["zmp"][-1], tr["cog"]["x"][-1]
    assert lo < zmp < hi and lo < cog < hi
    assert zmp == pytest.approx(tr["zmp_ref"][-1], abs=0.005)


def check_straddle(doc):
    """The double support with the obstacle between the feet: the rear ankle at
    rear_ankle_x, the front at front_ankle_x; the hip near X_hDS (the feasibility checked
    it within ± hip_tolerance: δ_DS "does not vary too much after the second preview")."""
    tr, so = doc["trajectory"], doc["step_over"]
    t = np.asarray(tr["t"])
    kinds = {f.get("kind"): f for f in doc["footholds"]}
    first, second = kinds["first_over"], kinds["second_over"]
    assert first["foot"] == so["first_leg"] != second["foot"]
    assert first["x"] == pytest.approx(so["front_ankle_x"], abs=2 * ROUND)
    m = (t >= first["touch_down"] - 1e-9) & (t <= second["lift_off"] + 1e-9)
    assert m.sum() >= 2
    assert np.asarray(tr[first["foot"]]["ankle"]["x"])[m] == pytest.approx(
        so["front_ankle_x"], abs=2 * ROUND
    )
    assert np.asarray(tr[second["foot"]]["ankle"]["x"])[m] == pytest.approx(
        so["rear_ankle_x"], abs=2 * ROUND
    )
    mid = round(0.5 * (first["touch_down"] + second["lift_off"]) / doc["request"]["sample_time"])
    tol = doc["request"]["gait"]["hip_tolerance"]
    assert abs(tr["hip"]["x"][mid] - so["hip_x_double_support"]) <= tol
    assert tr["hip"]["z"][mid] == pytest.approx(so["hip_height"], abs=2 * ROUND)


def check_first_leg_crosses_first(doc):
    tr, so = doc["trajectory"], doc["step_over"]
    _, x1, _ = boundary_of(doc)
    t = np.asarray(tr["t"])
    past = {s: t[np.flatnonzero(np.asarray(tr[s]["ankle"]["x"]) > x1)[0]] for s in SIDES}
    first = so["first_leg"]
    other = "left" if first == "right" else "right"
    assert past[first] < past[other]


# every property a returned plan must have (name -> check(doc, request))
CHECKS = {
    "contract": check_contract_fields,
    "time": lambda doc, req: check_time(doc),
    "link_lengths": lambda doc, req: check_link_lengths(doc),
    "support_feet": lambda doc, req: check_support_feet(doc),
    "clearance": lambda doc, req: check_clearance(doc),
    "min_clearance_reported": lambda doc, req: check_min_clearance_reported(doc),
    "zmp_in_support": lambda doc, req: check_zmp(doc),
    "knees_joints": lambda doc, req: check_knees_and_joints(doc),
    "ends_standing_past": lambda doc, req: check_ends_standing_past(doc),
    "straddle": lambda doc, req: check_straddle(doc),
    "first_leg_first": lambda doc, req: check_first_leg_crosses_first(doc),
    "feet_above_floor": lambda doc, req: check_feet_above_floor(doc),
    "joint_limits": lambda doc, req: check_joint_limits(doc),
    "second_loop_5x": lambda doc, req: check_second_loop_ratio(doc),
}


def check_executable_3d(doc: dict, req: dict) -> None:
    """Every property of CHECKS but two of the chain's own (the optimiser keeps the ZMP in
    the soles without tracking the reference, and may move the straddle's hip beyond δ_DS's
    tolerance), and every joint's speed and torque within its limit at every sample, from
    the published joints and torques (the yaw and roll joints of a 3-D plan included)."""
    for name, check in CHECKS.items():
        if name not in ("second_loop_5x", "straddle"):
            check(doc, req)
    robot, tr, T = doc["robot"], doc["trajectory"], doc["request"]["sample_time"]
    for key, q in tr["joints"].items():
        name = key.split("_", 1)[1]
        speed = np.abs(np.gradient(np.asarray(q), T)).max()
        assert speed <= robot["speed_limits"][name] * (1 + 1e-6), (key, speed)
        tau = np.abs(np.asarray(tr["joint_torques"][key])).max()
        assert tau <= robot["torque_limits"][name] * (1 + 1e-6), (key, tau)


# the paper's case ---------------------------------------------------------------------
PAPER_REQUEST = {
    "obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0},
    "safety_margin": {"horizontal": 0.03, "vertical": 0.03},
    "limits": "report",
}


def test_plan_document_has_every_contract_field(paper_document) -> None:
    check_contract_fields(paper_document, PAPER_REQUEST)
    assert paper_document["request"]["robot"] == "hrp2"
    assert paper_document["robot"]["name"] == "hrp2"


def test_time_is_uniform_at_the_sample_time(paper_document) -> None:
    check_time(paper_document)
    assert paper_document["request"]["sample_time"] == SAMPLE_TIME


def test_link_lengths_are_kept(paper_document) -> None:
    check_link_lengths(paper_document)


def test_no_leg_outline_enters_the_safety_boundary(paper_document) -> None:
    d = check_clearance(paper_document)
    # the front heel stands 1 mm behind the boundary's far face in the straddle: 3.1 cm from
    # the obstacle; nothing comes closer
    assert d == pytest.approx(0.031, abs=1e-4)
    check_min_clearance_reported(paper_document)


def test_support_feet_are_flat_and_do_not_slide(paper_document) -> None:
    check_support_feet(paper_document)


def test_zmp_stays_in_the_support_region(paper_document) -> None:
    check_zmp(paper_document)


def test_knees_and_joint_angles(paper_document) -> None:
    check_knees_and_joints(paper_document)


def test_the_robot_ends_standing_past_the_obstacle(paper_document) -> None:
    check_ends_standing_past(paper_document)


def test_straddle_and_first_leg(paper_document) -> None:
    check_straddle(paper_document)
    check_first_leg_crosses_first(paper_document)
    so = paper_document["step_over"]
    assert so["first_leg"] == "right"
    # the straddle's own sizing: the request's tolerance and the first knee bend
    assert so["hip_tolerance"] == 0.02 == paper_document["diagnostics"]["straddle_hip_tolerance"]
    assert so["knee_min"] == pytest.approx(math.radians(45.0), abs=1e-4)


def test_hip_raised_for_the_second_leg(paper_document) -> None:
    # the paper's case needs the ΔZ_h of eq. 6 (Fig. 5c): the trailing knee cannot pass the
    # 0.23 m boundary at the straddle's hip height
    d, tr = paper_document["diagnostics"], paper_document["trajectory"]
    assert d["hip_height_raised"] is True
    assert np.max(tr["hip"]["z"]) > paper_document["step_over"]["hip_height"] + 0.01


def test_second_loop_cancels_most_of_the_zmp_error(paper_document) -> None:
    e1, e2 = check_zmp(paper_document)
    print(f"max ZMP error: first loop {e1 * 1e3:.1f} mm, final {e2 * 1e3:.1f} mm")
    check_second_loop_ratio(paper_document)
    # Kajita 2003 reports 1.2 cm after the second loop on HRP-2 walking
    assert e2 < 0.012


def test_feet_stay_above_the_floor(paper_document) -> None:
    check_feet_above_floor(paper_document)


@pytest.mark.xfail(
    strict=True,
    reason="planner bug (known to the lead: reported as diagnostics.joint_limit_excess, not "
    "enforced), measured after commit 4f9a0fe: the trailing (left) hip reaches 57.4 deg at "
    "t = 9.185 s, past HRP-2's 42 deg extension limit (robot.joint_limits.hip in the document)",
)
def test_joint_angles_stay_within_the_robot_limits(paper_document) -> None:
    check_joint_limits(paper_document)


def test_plan_object_agrees_with_its_document(paper_plan, paper_document) -> None:
    f = paper_plan.feasibility
    so = paper_document["step_over"]
    assert f.feasible
    assert so["step_length"] == pytest.approx(f.step_length, abs=ROUND)
    assert so["hip_height"] == pytest.approx(f.hip_height, abs=ROUND)
    assert paper_plan.diagnostics is paper_document["diagnostics"]
    np.testing.assert_allclose(
        paper_document["trajectory"]["zmp"], paper_plan.mb_final.zmp, atol=ROUND
    )


# the Python entry point ------------------------------------------------------------------
@pytest.mark.parametrize(
    "bad",
    [
        {},
        {"obstacle": {"height": 0.2, "width": 0.05}},
        {"obstacle": {"height": -0.2, "width": 0.05, "distance": 1.0}},
        {"obstacle": {"height": 0.2, "width": 0.05, "distance": 1.0}, "extra": 1},
        {"obstacle": {"height": "0.2", "width": 0.05, "distance": 1.0}},
        {"obstacle": {"height": 0.2, "width": 0.05, "distance": 1.0}, "robot": "asimo"},
        {"obstacle": {"height": 0.2, "width": 0.05, "distance": 1.0}, "first_leg": "middle"},
        '{"obstacle": {"height": NaN, "width": 0.05, "distance": 1.0}}',
    ],
)
def test_bad_input_is_a_422_problem(bad) -> None:
    with pytest.raises(Problem) as exc:
        planner.plan(bad)
    p = exc.value
    assert p.status == 422
    assert p.slug == "validation-error"
    assert p.detail
    doc = p.document()
    assert doc["type"].endswith("/validation-error") and doc["status"] == 422


def test_refused_obstacle_is_a_422_problem_with_a_reason() -> None:
    with pytest.raises(Problem) as exc:
        planner.plan({"obstacle": {"height": 0.60, "width": 0.05, "distance": 1.0}})
    p = exc.value
    assert (p.status, p.slug) == (422, "obstacle-infeasible")
    assert p.detail and p.extra["reason"] == p.detail
    assert p.document()["type"].endswith("/obstacle-infeasible")


def test_a_coarser_sample_time_leaves_no_foot_under_the_floor() -> None:
    """Found by random requests: at 7.5 ms samples the hip-frame ankle polynomials left the
    world ankle 4.3 um under its resting height before touch-down (they meet the hip's
    finite-difference velocity there), and the plan was refused ('0.0 mm under the
    floor'). The swing ankle is now kept at or above its resting height."""
    req = {
        "obstacle": {"height": 0.0947, "width": 0.056, "distance": 0.975},
        "safety_margin": {"horizontal": 0.0713, "vertical": 0.0252},
        "first_leg": "left",
        "sample_time": 0.0075,
        "limits": "report",
    }
    doc = planner.plan(req).document()
    check_feet_above_floor(doc)
    za = doc["robot"]["ankle_height"]
    for side in SIDES:
        assert np.asarray(doc["trajectory"][side]["ankle"]["z"]).min() >= za - 1e-9


def test_an_unreachable_ankle_is_refused_with_its_side_and_time() -> None:
    # 0.02 x 0.30 m: the leading (right) foot's landing leaves the leg's reach in the chain
    # (docs/decisions.md); by default the second stage makes it executable from there
    # (tests/test_executable.py), so the chain alone is asked here.
    with pytest.raises(Problem) as exc:
        planner.plan(
            {"obstacle": {"height": 0.02, "width": 0.30, "distance": 1.0}, "limits": "report"}
        )
    p = exc.value
    assert (p.status, p.slug) == (422, "obstacle-infeasible")
    m = re.search(r"the (left|right) ankle is out of the leg's reach at t = ([\d.]+) s", p.detail)
    assert m, p.detail
    assert m.group(1) == "right"
    assert 5.0 < float(m.group(2)) < 12.0  # in the crossing, not a sample index
    assert "sample" not in p.detail


def test_joint_speeds_and_accelerations_are_reported(paper_document) -> None:
    """diagnostics.max_joint_speed / max_joint_acceleration are the largest finite
    differences of the document's own joint series (the planner does not limit them: the
    robot model has no speed limits; an integrator compares them with its robot's)."""
    d, tr = paper_document["diagnostics"], paper_document["trajectory"]
    T = paper_document["request"]["sample_time"]
    for name in ("hip", "knee", "ankle"):
        v = [np.asarray(tr["joints"][f"{side}_{name}"]) for side in SIDES]
        speed = max(float(np.abs(np.gradient(x, T)).max()) for x in v)
        acc = max(float(np.abs(np.diff(x, 2)).max()) / T**2 for x in v)
        assert d["max_joint_speed"][name] == pytest.approx(speed, abs=1e-3)
        assert d["max_joint_acceleration"][name] == pytest.approx(acc, abs=0.5)
        assert 0.5 < speed < 50.0  # the legs move, and no sample jumps


def test_a_standing_start_too_short_names_the_phase_and_the_shortest_that_works() -> None:
    # Issue 26 (schemathesis): gait.step_times.start 0.2 s was refused with "the ZMP would
    # leave the support region by 0.629 m at t = 0.000 s" and nothing a caller could act on.
    def req(start: float) -> dict:
        return {
            "obstacle": {"height": 0.20, "width": 0.05, "distance": 1.0},
            "limits": "report",
            "plane": "sagittal",  # the chain alone (in 3-D its knees need the second stage)
            "gait": {"step_times": {"start": start}},
        }

    with pytest.raises(Problem) as exc:
        planner.plan(req(0.2))
    p = exc.value
    assert p.status == 422 and p.slug == "obstacle-infeasible"
    assert p.extra["zmp_exit_t"] < 0.2
    assert "the robot stands 0.2 s before its first step (gait.step_times.start)" in p.detail
    shortest = p.extra["shortest_start"]
    assert 0.2 < shortest <= 2.0
    assert f"with {shortest:g} s or more it stays inside the soles" in p.detail
    assert p.extra["reason"] == p.detail
    # what it names holds: from the shortest start on the robot stands balanced (here the
    # whole plan passes), a step less and the ZMP leaves the soles while it stands
    assert planner.plan(req(shortest)).feasibility.feasible
    with pytest.raises(Problem) as less:
        planner.plan(req(round(shortest - 0.1, 6)))
    assert less.value.extra["zmp_exit_t"] < shortest - 0.1
