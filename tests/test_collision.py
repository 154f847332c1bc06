"""Segment and box geometry of the collision checks (planner.robot.collision; paper §IV.A,
eqs. 2-3).

Eq. 2: A(a, b, c) = x_a (z_b − z_c) + x_b (z_c − z_a) + x_c (z_a − z_b) (twice the signed
triangle area, positive counter-clockwise). Eq. 3: segments (l1, l2) and (o1, o2) do not
intersect iff max(A(l1,l2,o1) A(l1,l2,o2), A(o1,o2,l1) A(o1,o2,l2)) > 0, so a touching
configuration (a product = 0) counts as a collision.

The box tests are checked against independent brute-force references: the segment sampled
densely and every sample tested against the box (hit) or its distance to the box computed
by the textbook point-to-rectangle formula (distance).
"""

from __future__ import annotations

import numpy as np
import pytest

from planner.robot.collision import (
    Boundary,
    box_corners,
    oriented_area,
    segments_box_distance,
    segments_hit_box,
    segments_intersect,
)

P = np.array


# eq. 2 -------------------------------------------------------------------------------
def test_oriented_area_by_hand() -> None:
    # (0,0), (1,0), (0,1): 0 (0 − 1) + 1 (1 − 0) + 0 (0 − 0) = 1, counter-clockwise
    assert float(oriented_area(P([0.0, 0.0]), P([1.0, 0.0]), P([0.0, 1.0]))) == 1.0
    # (1,2), (4,6), (−1,3): 1 (6 − 3) + 4 (3 − 2) + (−1)(2 − 6) = 3 + 4 + 4 = 11
    assert float(oriented_area(P([1.0, 2.0]), P([4.0, 6.0]), P([-1.0, 3.0]))) == 11.0
    # swapping two points reverses the orientation
    assert float(oriented_area(P([4.0, 6.0]), P([1.0, 2.0]), P([-1.0, 3.0]))) == -11.0
    # collinear points: zero
    assert float(oriented_area(P([0.0, 0.0]), P([1.0, 1.0]), P([3.0, 3.0]))) == 0.0


def test_oriented_area_is_twice_the_signed_triangle_area_and_broadcasts() -> None:
    rng = np.random.default_rng(2)
    a, b, c = (rng.uniform(-1, 1, (50, 2)) for _ in range(3))
    got = oriented_area(a, b, c)
    assert got.shape == (50,)
    # independent: the cross product (b − a) x (c − a)
    u, v = b - a, c - a
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    np.testing.assert_allclose(got, cross, atol=1e-14)
    # broadcasting of one point against many
    np.testing.assert_allclose(
        oriented_area(a, b, c[0]), oriented_area(a, b, np.tile(c[0], (50, 1)))
    )


# eq. 3 -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("p1", "p2", "q1", "q2", "expected", "case"),
    [
        ((0, 0), (1, 1), (0, 1), (1, 0), True, "crossing X"),
        ((0, 0), (2, 0), (1, -1), (1, 1), True, "crossing +"),
        ((0, 0), (1, 0), (0, 1), (1, 1), False, "parallel, apart"),
        ((0, 0), (1, 1), (1, 0), (2, 1), False, "parallel diagonals, apart"),
        ((0, 0), (1, 0), (0.5, 0), (0.5, 1), True, "T: an end on the other segment (touching)"),
        ((0, 0), (1, 0), (1, 0), (2, 1), True, "sharing an end point (touching)"),
        ((0, 0), (1, 0), (2, -1), (2, 1), False, "disjoint, not parallel"),
        ((0, 0), (1, 0), (0.5, 0.1), (0.5, 1), False, "disjoint, the line crosses the other"),
        ((0, 0), (2, 0), (1, 0), (3, 0), True, "collinear, overlapping"),
        ((0, 0), (3, 0), (1, 0), (2, 0), True, "collinear, one inside the other"),
    ],
)
def test_segments_intersect_cases(p1, p2, q1, q2, expected, case) -> None:
    args = [np.asarray(v, dtype=float) for v in (p1, p2, q1, q2)]
    assert bool(segments_intersect(*args)) is expected, case
    # symmetric in the two segments and in the order of their end points
    assert bool(segments_intersect(args[2], args[3], args[0], args[1])) is expected, case
    assert bool(segments_intersect(args[1], args[0], args[3], args[2])) is expected, case


# Found by these tests and fixed: eq. 3 taken literally reads collinear segments (all four
# oriented areas 0) as touching even when they are apart on their line; a leg edge level
# with the box top anywhere in x was a "hit" and a clearance of 0.


def test_collinear_disjoint_segments_do_not_meet() -> None:
    a, b, c, d = P([0.0, 0.0]), P([1.0, 0.0]), P([2.0, 0.0]), P([3.0, 0.0])
    assert not bool(segments_intersect(a, b, c, d))


def test_segments_intersect_against_a_parametric_solution() -> None:
    # Independent reference for general position: solve p1 + s (p2 − p1) = q1 + u (q2 − q1).
    rng = np.random.default_rng(3)
    p1, p2, q1, q2 = (rng.uniform(0, 1, (2000, 2)) for _ in range(4))
    r, s_ = p2 - p1, q2 - q1
    den = r[:, 0] * s_[:, 1] - r[:, 1] * s_[:, 0]
    w = q1 - p1
    s = (w[:, 0] * s_[:, 1] - w[:, 1] * s_[:, 0]) / den
    u = (w[:, 0] * r[:, 1] - w[:, 1] * r[:, 0]) / den
    ref = (s >= 0) & (s <= 1) & (u >= 0) & (u <= 1)
    got = segments_intersect(p1, p2, q1, q2)
    assert got.shape == (2000,)
    assert 0.05 < ref.mean() < 0.95  # both outcomes exercised
    np.testing.assert_array_equal(got, ref)


# the safety boundary box ---------------------------------------------------------------
B = Boundary(1.0, 1.2, 0.25)  # x0, x1, top (a 0.14 m wide, 0.22 m high obstacle + 3 cm)


def test_box_corners_are_o1_to_o4() -> None:
    # Fig. 4: o1 near foot, o2 near top, o3 far top, o4 far foot
    np.testing.assert_array_equal(
        box_corners(B), [[1.0, 0.0], [1.0, 0.25], [1.2, 0.25], [1.2, 0.0]]
    )


def _samples(p: np.ndarray, q: np.ndarray, n: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)[None, :, None]
    return p[:, None, :] + s * (q - p)[:, None, :]  # (nseg, n, 2)


def _in_box(pts: np.ndarray, x0: float, x1: float, z0: float, top: float) -> np.ndarray:
    x, z = pts[..., 0], pts[..., 1]
    return (x > x0) & (x < x1) & (z > z0) & (z < top)


def _random_segments(rng, n, z_lo):
    p = np.column_stack([rng.uniform(0.7, 1.5, n), rng.uniform(z_lo, 0.5, n)])
    # a mix of long segments and short ones (leg outline edges are 2-25 cm)
    length = np.where(
        rng.uniform(size=n) < 0.5, rng.uniform(0.01, 0.08, n), rng.uniform(0.1, 0.6, n)
    )
    ang = rng.uniform(0, 2 * np.pi, n)
    q = p + length[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    return p, q


def test_segments_hit_box_against_dense_sampling() -> None:
    """Reference: a sample strictly inside the box shrunk by eps proves a hit; no sample in
    the box grown by eps (sample spacing < eps) proves a miss; the rest is ambiguous (within
    eps of the box outline) and skipped. Segments may dip below the floor: the floor edge
    is not a box edge, but a straight segment cannot enter and leave through it."""
    rng = np.random.default_rng(7)
    eps = 1e-3
    p, q = _random_segments(rng, 3000, -0.1)
    pts = _samples(p, q, 1201)  # spacing <= 0.6 / 1200 = 5e-4 < eps
    surely = _in_box(pts, B.x0 + eps, B.x1 - eps, eps, B.top - eps).any(axis=1)
    maybe = _in_box(pts, B.x0 - eps, B.x1 + eps, -eps, B.top + eps).any(axis=1)
    got = segments_hit_box(p, q, B)
    assert got.shape == (3000,)
    assert np.all(got[surely]), "segments through the box must be reported"
    assert not np.any(got[~maybe]), "segments away from the box must not be reported"
    decided = surely | ~maybe
    assert decided.mean() > 0.97
    assert 0.1 < surely.mean() < 0.9  # both outcomes exercised


def test_segments_hit_box_special_cases() -> None:
    cases = [
        (((1.05, 0.1), (1.1, 0.2)), True, "entirely inside"),
        (((0.9, 0.1), (1.3, 0.1)), True, "through both faces, endpoints outside"),
        (((1.1, 0.4), (1.1, 0.2)), True, "through the top"),
        (((0.9, 0.1), (0.95, 0.3)), False, "in front"),
        (((0.9, 0.3), (1.3, 0.3)), False, "above"),
        (
            ((0.7, 0.0), (0.95, 0.0)),
            False,
            "a sole on the floor in front: the floor edge is left out",
        ),
        (((0.9, 0.0), (1.3, 0.0)), True, "along the floor through o1 (touching, eq. 3)"),
        (((0.9, 0.25), (1.0, 0.25)), True, "touching o2 along the top line (eq. 3)"),
        (((0.95, 0.3), (1.05, 0.2)), True, "cutting the corner o2"),
        (((0.95, 0.3), (1.05, 0.28)), False, "over the corner o2"),
    ]
    for (a, b), expected, case in cases:
        assert bool(segments_hit_box(P(a), P(b), B)) is expected, case


def test_segment_level_with_the_top_far_away_is_not_a_hit() -> None:
    # horizontal, at the height of the top edge o2-o3, 0.1 m in front of the box
    p, q = P([0.6, B.top]), P([0.9, B.top])
    assert not bool(segments_hit_box(p, q, B))


def test_distance_of_a_segment_level_with_the_top() -> None:
    p, q = P([0.6, B.top]), P([0.9, B.top])
    assert float(segments_box_distance(p, q, B.x0, B.x1, B.top)) == pytest.approx(0.1)


def test_segments_hit_box_broadcasts() -> None:
    rng = np.random.default_rng(11)
    p, q = _random_segments(rng, 24, 0.0)
    got = segments_hit_box(p.reshape(2, 3, 4, 2), q.reshape(2, 3, 4, 2), B)
    assert got.shape == (2, 3, 4)
    np.testing.assert_array_equal(got.ravel(), segments_hit_box(p, q, B))


def _point_box_distance_ref(pts: np.ndarray, x0: float, x1: float, top: float) -> np.ndarray:
    # textbook distance from a point to the closed rectangle [x0, x1] x [0, top]
    dx = np.maximum.reduce([x0 - pts[..., 0], np.zeros(pts.shape[:-1]), pts[..., 0] - x1])
    dz = np.maximum.reduce([-pts[..., 1], np.zeros(pts.shape[:-1]), pts[..., 1] - top])
    return np.hypot(dx, dz)


def test_segments_box_distance_against_dense_sampling() -> None:
    # Above the floor (legs are): the reference is the minimum over 1201 samples of the
    # point-to-rectangle distance; its error is at most half the spacing (<= 2.5e-4 m).
    rng = np.random.default_rng(13)
    p, q = _random_segments(rng, 3000, 0.0)
    q[:, 1] = np.abs(q[:, 1])  # keep both ends above the floor
    pts = _samples(p, q, 1201)
    ref = _point_box_distance_ref(pts, B.x0, B.x1, B.top).min(axis=1)
    got = segments_box_distance(p, q, B.x0, B.x1, B.top)
    assert got.shape == (3000,)
    assert (ref > 0.05).mean() > 0.2 and (ref < 1e-9).mean() > 0.05  # far, near and hits
    np.testing.assert_allclose(got, ref, atol=1e-3)
    # the distance is 0 exactly where the hit test reports a contact
    hit = segments_hit_box(p, q, B)
    assert np.all(got[hit] == 0.0)
    assert np.all(got[~hit] > 0.0)


def test_segments_box_distance_by_hand() -> None:
    # a vertical segment 0.1 m in front of the near face: 0.1; one 0.05 m above the top: 0.05;
    # one pointing at o3 from 3-4-5 away: 0.05
    p = P([[0.9, 0.0], [1.05, 0.3], [1.23, 0.29]])
    q = P([[0.9, 0.2], [1.15, 0.3], [1.5, 0.5]])
    np.testing.assert_allclose(segments_box_distance(p, q, B.x0, B.x1, B.top), [0.1, 0.05, 0.05])


def test_segments_hit_box_is_eq3_on_the_three_edges_bit_for_bit() -> None:
    """The written-out box test gives exactly what segments_intersect (eq. 3) gives on
    o1-o2, o2-o3, o3-o4 plus the inside test, including touching and collinear cases
    on a grid of round numbers and random segments."""
    b = Boundary(0.0, 0.2, 0.2)
    o = box_corners(b)
    g = np.round(np.arange(-0.1, 0.35, 0.05), 2)
    grid = np.array(np.meshgrid(g, g, g, g, indexing="ij")).reshape(4, -1).T
    rng = np.random.default_rng(5)
    rand = rng.uniform(-0.1, 0.3, (20000, 4))
    for s in (grid, rand):
        p, q = s[:, :2], s[:, 2:]
        inside = [
            (v[:, 0] > b.x0) & (v[:, 0] < b.x1) & (v[:, 1] < b.top) & (v[:, 1] > 0) for v in (p, q)
        ]
        ref = inside[0] | inside[1]
        for i in range(3):
            ref |= segments_intersect(p, q, o[i], o[i + 1])
        np.testing.assert_array_equal(segments_hit_box(p, q, b), ref)


def test_leg_segments_match_frame_point_of_each_outline_point() -> None:
    """The one-expression transform of every outline point equals kinematics.frame_point
    applied link by link (bit for bit), for arrays and scalars."""
    from planner.robot.builtin import get_builtin
    from planner.robot.collision import leg_segments
    from planner.robot.kinematics import LegAngles, frame_point, leg_fk

    robot = get_builtin("hrp2")
    rng = np.random.default_rng(2)
    n = 500
    hx, hz = rng.uniform(0.5, 1.5, n), rng.uniform(0.4, 0.7, n)
    leg = LegAngles(rng.uniform(-1, 1.5, n), rng.uniform(-1.5, 1, n), rng.uniform(-0.5, 0.5, n))
    s = leg_segments(robot, hx, hz, leg)
    knee, ankle = leg_fk(robot, hx, hz, leg)
    frames = ((hx, hz, leg.thigh), (knee[0], knee[1], leg.shank), (ankle[0], ankle[1], leg.foot))
    polys = (robot.outlines.thigh, robot.outlines.shank, robot.outlines.foot)
    k = 0
    for link, ((ox, oz, phi), poly) in enumerate(zip(frames, polys, strict=True)):
        pts = [frame_point(ox, oz, phi, px, pz) for px, pz in poly]
        ends = [1] if len(poly) == 2 else [*range(1, len(poly)), 0]
        for i, j in zip(range(len(ends)), ends, strict=True):
            np.testing.assert_array_equal(s.p[:, k], np.stack(pts[i], -1))
            np.testing.assert_array_equal(s.q[:, k], np.stack(pts[j], -1))
            assert s.link[k] == link
            k += 1
    assert k == s.p.shape[1]
    one = leg_segments(robot, 1.0, 0.55, LegAngles(0.2, -0.1, 0.0))
    np.testing.assert_array_equal(
        one.p, leg_segments(robot, hx[:1] * 0 + 1.0, 0.55, LegAngles(0.2, -0.1, 0.0)).p[0]
    )


def test_min_segments_box_distance_is_the_minimum_of_the_distances() -> None:
    from planner.robot.collision import min_segments_box_distance

    rng = np.random.default_rng(8)
    for scale, n in ((0.05, 30), (0.5, 5000), (2.0, 20000)):
        p = rng.uniform(-scale, scale, (n, 2)) + np.array([0.1, 0.1])
        q = p + rng.normal(0.0, 0.05, (n, 2))
        ref = float(segments_box_distance(p, q, B.x0, B.x1, B.top).min())
        assert min_segments_box_distance(p, q, B.x0, B.x1, B.top) == ref
    # shaped like a plan's check: [sample, segment, 2]
    p3, q3 = p.reshape(100, 200, 2), q.reshape(100, 200, 2)
    ref = float(segments_box_distance(p3, q3, B.x0, B.x1, B.top).min())
    assert min_segments_box_distance(p3, q3, B.x0, B.x1, B.top) == ref


def _random_poses(seed: int, n: int = 2000):
    """HRP-2 and n random leg poses with the hip around a box near x = 1 m."""
    from planner.robot.builtin import get_builtin
    from planner.robot.kinematics import LegAngles

    rng = np.random.default_rng(seed)
    hx, hz = rng.uniform(0.8, 1.2, n), rng.uniform(0.45, 0.7, n)
    leg = LegAngles(rng.uniform(-1, 1.5, n), rng.uniform(-1.5, 1, n), rng.uniform(-0.5, 0.5, n))
    return get_builtin("hrp2"), hx, hz, leg


def test_leg_hits_box_is_any_segment_hit() -> None:
    """The fused per-pose test (segment axis first) gives exactly
    segments_hit_box(...).any(-1) on leg_segments, for batches, 2-d batches and one pose,
    on boxes placed so that many legs cross them."""
    from planner.robot.collision import leg_hits_box, leg_segments
    from planner.robot.kinematics import LegAngles

    robot, hx, hz, leg = _random_poses(4)
    n = hx.size
    for box in (Boundary(0.9, 1.0, 0.25), Boundary(1.0, 1.3, 0.1), Boundary(0.0, 0.1, 0.2)):
        s = leg_segments(robot, hx, hz, leg)
        ref = segments_hit_box(s.p, s.q, box).any(axis=-1)
        assert 0 < ref.sum() < n or box.x1 < 0.5
        np.testing.assert_array_equal(leg_hits_box(robot, hx, hz, leg, box), ref)
        two = LegAngles(*(a.reshape(40, 50) for a in (leg.thigh, leg.shank, leg.foot)))
        np.testing.assert_array_equal(
            leg_hits_box(robot, hx.reshape(40, 50), hz.reshape(40, 50), two, box),
            ref.reshape(40, 50),
        )
        one = LegAngles(float(leg.thigh[0]), float(leg.shank[0]), float(leg.foot[0]))
        assert bool(leg_hits_box(robot, float(hx[0]), float(hz[0]), one, box)) == ref[0]


def test_leg_hits_box_with_another_box_for_the_foot() -> None:
    """foot_box: the foot's segments against it, the others against the main box, as
    two segments_hit_box calls on leg_segments give."""
    from planner.robot.collision import leg_hits_box, leg_segments

    robot, hx, hz, leg = _random_poses(6)
    n = hx.size
    s = leg_segments(robot, hx, hz, leg)
    foot = s.link == 2
    grown, box = Boundary(0.88, 1.02, 0.27), Boundary(0.9, 1.0, 0.25)
    ref = segments_hit_box(s.p[:, ~foot], s.q[:, ~foot], grown).any(axis=-1)
    ref |= segments_hit_box(s.p[:, foot], s.q[:, foot], box).any(axis=-1)
    assert 0 < ref.sum() < n
    np.testing.assert_array_equal(leg_hits_box(robot, hx, hz, leg, grown, foot_box=box), ref)
