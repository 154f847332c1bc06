"""Leg outlines against the safety boundary (paper §IV.A, eqs. 2-3).

Segment intersection by oriented areas (eq. 2),
    A(a, b, c) = x_a (z_b − z_c) + x_b (z_c − z_a) + x_c (z_a − z_b),
and segments (l1, l2), (o1, o2) do not intersect iff (eq. 3)
    max(A(l1, l2, o1) A(l1, l2, o2), A(o1, o2, l1) A(o1, o2, l2)) > 0.
A touching configuration (a product = 0) counts as a collision.

A leg outline is in collision with the boundary box when one of its segments crosses
a box edge (o1-o2, o2-o3, o3-o4) or lies inside the box. Every
function broadcasts over leading axes, so a search checks thousands of candidate
configurations, or a whole trajectory, in one call.

Outlines are a link's 2 points (one segment) or >= 3 points (a closed polygon); the
product checks thigh, shank (the paper's l1..l7, closed) and foot of both legs, a
superset of the paper's front-l1..l4 / rear-l5..l7 pairs.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from planner.robot.kinematics import LegAngles
from planner.robot.model import Outlines, RobotModel


@dataclass(frozen=True)
class Boundary:
    """The safety boundary o1..o4 (paper Fig. 4): the obstacle grown by the
    margins (planner.problem.boundary_around), the box every leg outline must stay out of.

    o1 = (x0, 0) near foot, o2 = (x0, top) near top, o3 = (x1, top), o4 = (x1, 0)."""

    x0: float  # m, near face
    x1: float  # m, far face
    top: float  # m


def oriented_area(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Eq. 2 for point arrays [..., 2]."""
    return (
        a[..., 0] * (b[..., 1] - c[..., 1])
        + b[..., 0] * (c[..., 1] - a[..., 1])
        + c[..., 0] * (a[..., 1] - b[..., 1])
    )


def segments_intersect(
    p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray
) -> np.ndarray:
    """Eq. 3: True where segment (p1, p2) meets segment (q1, q2) (broadcasting)."""
    a1, a2 = oriented_area(p1, p2, q1), oriented_area(p1, p2, q2)
    a3, a4 = oriented_area(q1, q2, p1), oriented_area(q1, q2, p2)
    hit = ~(np.maximum(a1 * a2, a3 * a4) > 0.0)
    # Eq. 3 reads collinear segments (all four areas 0) as touching even when they are
    # apart on their common line: there, intersect only if their extents overlap.
    col = (a1 == 0.0) & (a2 == 0.0) & (a3 == 0.0) & (a4 == 0.0)
    if np.any(col):
        ov = np.ones(np.shape(col), dtype=bool)
        for ax in (0, 1):
            lo = np.maximum(
                np.minimum(p1[..., ax], p2[..., ax]), np.minimum(q1[..., ax], q2[..., ax])
            )
            hi = np.minimum(
                np.maximum(p1[..., ax], p2[..., ax]), np.maximum(q1[..., ax], q2[..., ax])
            )
            ov &= lo <= hi
        hit = np.where(col, ov, hit)
    return hit


def box_corners(b: Boundary) -> np.ndarray:
    """o1..o4 (Fig. 4): near foot, near top, far top, far foot."""
    return np.array([[b.x0, 0.0], [b.x0, b.top], [b.x1, b.top], [b.x1, 0.0]])


def segments_hit_box(p: np.ndarray, q: np.ndarray, b: Boundary) -> np.ndarray:
    """True where segment (p, q) [..., 2] crosses or lies in the boundary box.

    Eq. 3 against o1-o2, o2-o3, o3-o4 (the floor edge is left out: a leg cannot enter
    from below, and a sole lying on the floor is collinear with it, which eq. 3 reports
    as a contact). Written out for the box's corners (:func:`_hit_box_xz`), with the
    same floating-point operations as :func:`segments_intersect` (bit-identical answers,
    tested), because every search and check calls it on thousands of segments."""
    p, q = np.broadcast_arrays(np.asarray(p, dtype=float), np.asarray(q, dtype=float))
    return _hit_box_xz(p[..., 0], p[..., 1], q[..., 0], q[..., 1], b)


def _hit_box_xz(
    px: np.ndarray,
    pz: np.ndarray,
    qx: np.ndarray,
    qz: np.ndarray,
    b: Boundary,
    filtered: bool = False,
) -> np.ndarray:
    """:func:`segments_hit_box` on the segments' coordinates (same-shape arrays);
    ``filtered``: every segment's bounding box is known to meet the box."""
    x0, x1, top = b.x0, b.x1, b.top
    if not filtered:
        # A segment whose bounding box misses the closed box has no point in common with
        # it: eq. 3 is evaluated on the others only (most of a search's legs are far away).
        near = (np.maximum(px, qx) >= x0) & (np.minimum(px, qx) <= x1)
        near &= np.minimum(pz, qz) <= top
        if near.size > 64 and 2 * np.count_nonzero(near) < near.size:
            out = np.zeros(near.shape, dtype=bool)
            out[near] = _hit_box_xz(px[near], pz[near], qx[near], qz[near], b, True)
            return out
    hit = ((px > x0) & (px < x1) & (pz < top) & (pz > 0.0)) | (
        (qx > x0) & (qx < x1) & (qz < top) & (qz > 0.0)
    )
    oz, cx, ax, az, bx, bz, az_bz = _edges(x0, x1, top, px.ndim)
    # A(p, q, o) of eq. 2 at the four corners o1 (x0, 0), o2 (x0, top), o3 (x1, top),
    # o4 (x1, 0), in oriented_area's order of operations: [corner, ...].
    a_lo = px * (qz - oz) + qx * (oz - pz)
    area = a_lo[[0, 1, 1, 0]] + cx * (pz - qz)
    # The edges o1-o2, o2-o3, o3-o4 at once, on that leading axis (one numpy call per
    # operation instead of three: most calls are small, so per-call overhead dominates);
    # each element sees the operations of a single edge's scalar arithmetic.
    a1, a2 = area[:3], area[1:]
    # A(o_i, o_j, p) and A(o_i, o_j, q)
    a3 = ax * (bz - pz) + bx * (pz - az) + px * az_bz
    a4 = ax * (bz - qz) + bx * (qz - az) + qx * az_bz
    cross = ~(np.maximum(a1 * a2, a3 * a4) > 0.0)
    zero = area == 0.0  # collinear needs both corner areas 0: rare, tested once first
    if zero.any():
        col = zero[:3] & zero[1:] & (a3 == 0.0) & (a4 == 0.0)
        for i in np.flatnonzero(col.reshape(3, -1).any(axis=1)):
            # collinear: only overlapping extents meet (segments_intersect)
            o_a = np.array([ax.flat[i], az.flat[i]])
            o_b = np.array([bx.flat[i], bz.flat[i]])
            p, q = np.stack((px, pz), axis=-1), np.stack((qx, qz), axis=-1)
            cross[i] = np.where(col[i], segments_intersect(p, q, o_a, o_b), cross[i])
    return hit | cross.any(axis=0)


@lru_cache(maxsize=64)
def _edges(x0: float, x1: float, top: float, ndim: int) -> tuple[np.ndarray, ...]:
    """The box's constants of :func:`_hit_box_xz`, shaped to broadcast against
    ``ndim``-dimensional coordinates on a leading axis: the corners' z (o1, o2) and x
    (o1..o4), the edges' start and end points and z differences (read-only)."""
    e = (-1,) + (1,) * ndim
    out = [np.array([0.0, top]), np.array([x0, x0, x1, x1])]
    ax, az = np.array([x0, x0, x1]), np.array([0.0, top, top])
    bx, bz = np.array([x0, x1, x1]), np.array([top, top, 0.0])
    out += [ax, az, bx, bz, az - bz]
    for a in out:
        a.flags.writeable = False
    return tuple(a.reshape(e) for a in out)


def _outline_indices(poly: tuple[tuple[float, float], ...]) -> tuple[np.ndarray, np.ndarray]:
    n = len(poly)
    if n == 2:
        return np.array([0]), np.array([1])
    i = np.arange(n)
    return i, (i + 1) % n  # closed polygon


@dataclass(frozen=True)
class LegSegments:
    """World segments of one leg's outline: start and end points [..., nseg, 2]."""

    p: np.ndarray
    q: np.ndarray
    link: np.ndarray  # (nseg,) 0 thigh, 1 shank, 2 foot
    local_p: np.ndarray  # (nseg, 2) the segment's start in its link frame
    local_q: np.ndarray


@lru_cache(maxsize=64)
def _outline_table(outlines: Outlines) -> tuple[np.ndarray, ...]:
    """Every outline point's local x and z and link (0 thigh, 1 shank, 2 foot), the
    segments' start and end point indices, their links, their local start and end
    points, and for leg_outline_xz's stacked [x; z] rows the points' link rows and
    local x and z twice over (read-only: the memo hands the same arrays to every call)."""
    pts, link, starts, ends, seg_link = [], [], [], [], []
    base = 0
    for k, poly in enumerate((outlines.thigh, outlines.shank, outlines.foot)):
        pts += list(poly)
        link += [k] * len(poly)
        i, j = _outline_indices(poly)
        starts.append(i + base)
        ends.append(j + base)
        seg_link.append(np.full(i.size, k))
        base += len(poly)
    loc = np.asarray(pts, dtype=float)
    si, ei = np.concatenate(starts), np.concatenate(ends)
    lx, lz, sl = loc[:, 0].copy(), loc[:, 1].copy(), np.concatenate(seg_link)
    link6 = np.concatenate((link, np.asarray(link) + 3))  # rows of [c; s] and [x; z]
    lx2, lz2 = np.concatenate((lx, lx)), np.concatenate((lz, lz))
    out = (lx, lz, np.asarray(link), si, ei, sl, loc[si], loc[ei], link6, lx2, lz2)
    for a in out:
        a.flags.writeable = False
    return out


def leg_outline_xz(
    robot: RobotModel, hip_x, hip_z, leg: LegAngles
) -> tuple[np.ndarray, np.ndarray]:
    """World x and z of every outline point of a leg, [point, ...] (vectorised over
    samples; the point axis first, so that gathering segments copies whole rows and
    reducing over them is a row reduction, both fast in numpy).

    Every outline point is transformed once (kinematics.frame_point's arithmetic, for
    all links in one numpy expression). The searches call this thousands of times on
    small arrays, where numpy's per-call overhead is most of the cost, so x and z share
    their numpy calls: the links' cosines and sines are one [6, ...] array (c of thigh,
    shank, foot, then s) and their origins one [2, 3, ...] array (x, then z, of hip,
    knee, ankle), each gathered per point in one call (its link's rows, ``link6``);
    every element still sees frame_point's operations."""
    link6, lx2, lz2 = _outline_table(robot.outlines)[8:11]
    n = lx2.size // 2
    # np.broadcast(...).shape: np.broadcast_shapes' answer in a quarter of its time
    shape = np.broadcast(hip_x, hip_z, leg.thigh, leg.shank, leg.foot).shape
    e = (-1,) + (1,) * len(shape)
    phi, cs, o = np.empty((3, *shape)), np.empty((6, *shape)), np.empty((2, 3, *shape))
    phi[0], phi[1], phi[2] = leg.thigh, leg.shank, leg.foot
    np.cos(phi, out=cs[:3])
    np.sin(phi, out=cs[3:])
    # Knee and ankle: kinematics.leg_fk's arithmetic (frame_point of (0, -L)) on the
    # cosines and sines the outline needs anyway, x += c * 0 - s * -L, z += s * 0 + c * -L:
    # both joints' increments in one call, then added up the chain, x and z together.
    neg = np.array([-robot.thigh_length, -robot.shank_length]).reshape(e)
    c, s = cs[:2], cs[3:5]
    o[0, 0], o[1, 0] = hip_x, hip_z
    np.subtract(c * 0.0, s * neg, out=o[0, 1:])
    np.add(s * 0.0, c * neg, out=o[1, 1:])
    o[:, 1] += o[:, 0]
    o[:, 2] += o[:, 1]
    # Per point: origin + (c lx - s lz, s lx + c lz), as [x; z] rows.
    g, origin = cs[link6], o.reshape(6, *shape)[link6]
    u, v = g * lx2.reshape(e), g * lz2.reshape(e)  # [c lx; s lx], [c lz; s lz]
    np.subtract(u[:n], v[n:], out=u[:n])
    np.add(u[n:], v[:n], out=u[n:])
    origin += u
    return origin[:n], origin[n:]


def knee_share(robot: RobotModel, link: Any, lz: Any) -> Any:
    """The share of the knee's move an outline point at local z ``lz`` (m) of ``link`` (0
    thigh, 1 shank, 2 foot) moves with: the thigh's from 0 at the hip to 1 at the knee, the
    shank's from 1 at the knee to 0 at the ankle, the foot's none (arrays broadcast)."""
    length = np.where(link == 0, robot.thigh_length, robot.shank_length)
    w = np.clip(-lz / length, 0.0, 1.0)
    return np.where(link == 0, w, np.where(link == 1, 1.0 - w, 0.0))


def shift_knee(
    robot: RobotModel, x: np.ndarray, z: np.ndarray, knee_shift: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The outline points of :func:`leg_outline_xz` [point, ...] with the knee moved by
    ``knee_shift`` ((2, ...) m, x and z): each thigh point by its share of the way from hip
    to knee, each shank point by its share of the way from ankle to knee, the foot's not.
    The x-z outline of a leg whose knee is elsewhere than the sagittal model's: the 3-D
    legs' (issue 27; their hip joints and ankles project where the sagittal ones are)."""
    lz, link = _outline_table(robot.outlines)[1:3]
    w = knee_share(robot, link, lz)
    e = (-1,) + (1,) * (x.ndim - 1)
    return x + w.reshape(e) * knee_shift[0], z + w.reshape(e) * knee_shift[1]


def leg_segments(robot: RobotModel, hip_x, hip_z, leg: LegAngles) -> LegSegments:
    """Outline segments of a leg in world coordinates (vectorised over samples):
    segments index into :func:`leg_outline_xz`'s points."""
    si, ei, seg_link, loc_p, loc_q = _outline_table(robot.outlines)[3:8]
    x, z = leg_outline_xz(robot, hip_x, hip_z, leg)
    allp = np.stack((np.moveaxis(x, 0, -1), np.moveaxis(z, 0, -1)), axis=-1)
    return LegSegments(allp[..., si, :], allp[..., ei, :], seg_link, loc_p, loc_q)


SegmentsXZ = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def leg_segments_xz(
    robot: RobotModel, hip_x, hip_z, leg: LegAngles, knee_shift: np.ndarray | None = None
) -> SegmentsXZ:
    """The outline segments' start and end coordinates px, pz, qx, qz, each
    [segment, ...]: :func:`leg_segments` in the layout the box test reads fastest
    (``knee_shift``: :func:`shift_knee`)."""
    si, ei = _outline_table(robot.outlines)[3:5]
    x, z = leg_outline_xz(robot, hip_x, hip_z, leg)
    if knee_shift is not None:
        x, z = shift_knee(robot, x, z, knee_shift)
    return x[si], z[si], x[ei], z[ei]


def segments_xz_hit_box(segments: SegmentsXZ, b: Boundary) -> np.ndarray:
    """True per pose [...] where any of the [segment, ...] segments meets the box."""
    return np.asarray(_hit_box_xz(*segments, b).any(axis=0))


def leg_hits_box(
    robot: RobotModel,
    hip_x,
    hip_z,
    leg: LegAngles,
    b: Boundary,
    foot_box: Boundary | None = None,
) -> np.ndarray:
    """True per pose [...] where the leg's outline meets the box: the same answers as
    ``segments_hit_box(s.p, s.q, b).any(axis=-1)`` on ``leg_segments``, with the segment
    axis first (contiguous coordinate rows, a row reduction at the end). ``foot_box``:
    another box for the foot's segments (a standing foot is checked against the boundary
    itself, the rest of the leg against a grown one)."""
    if foot_box is None:
        return segments_xz_hit_box(leg_segments_xz(robot, hip_x, hip_z, leg), b)
    si, ei, seg_link = _outline_table(robot.outlines)[3:6]
    x, z = leg_outline_xz(robot, hip_x, hip_z, leg)
    hit = np.zeros(x.shape[1:], dtype=bool)
    for part, box in ((seg_link != 2, b), (seg_link == 2, foot_box)):
        i, j = si[part], ei[part]
        hit |= _hit_box_xz(x[i], z[i], x[j], z[j], box).any(axis=0)
    return hit


def point_box_distance(p: np.ndarray, x0: float, x1: float, top: float) -> np.ndarray:
    """Distance from points [..., 2] to the box [x0, x1] x [0, top] (0 inside)."""
    dx = np.maximum(np.maximum(x0 - p[..., 0], p[..., 0] - x1), 0.0)
    dz = np.maximum(p[..., 1] - top, 0.0)
    return np.hypot(dx, dz)


def _point_segment_distance(c: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    d = q - p
    L2 = np.maximum((d * d).sum(-1), 1e-18)
    t = np.clip(((c - p) * d).sum(-1) / L2, 0.0, 1.0)
    e = p + t[..., None] * d - c
    return np.sqrt((e * e).sum(-1))


def segments_box_distance(
    p: np.ndarray, q: np.ndarray, x0: float, x1: float, top: float
) -> np.ndarray:
    """Distance between segments [..., 2] and the box [x0, x1] x [0, top] (0 on contact)."""
    b = Boundary(x0, x1, top)
    d = np.minimum(point_box_distance(p, x0, x1, top), point_box_distance(q, x0, x1, top))
    for c in box_corners(b)[1:3]:  # the top corners are the only ones above the floor
        d = np.minimum(d, _point_segment_distance(c, p, q))
    return np.where(segments_hit_box(p, q, b), 0.0, d)


def min_segments_box_distance(
    p: np.ndarray, q: np.ndarray, x0: float, x1: float, top: float
) -> float:
    """min over all segments of :func:`segments_box_distance` (m), computed exactly on
    the few segments that can hold it: the distance between a segment's bounding box and
    the box is a lower bound of its distance, so only segments whose bound is below the
    best exact distance found among the lowest bounds need the exact computation (a
    plan's check has ~60 000 segments, nearly all far from the obstacle)."""
    p = np.asarray(p, dtype=float).reshape(-1, 2)
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    lo, hi = np.minimum(p, q), np.maximum(p, q)
    gx = np.maximum(np.maximum(x0 - hi[:, 0], lo[:, 0] - x1), 0.0)
    gz = np.maximum(np.maximum(0.0 - hi[:, 1], lo[:, 1] - top), 0.0)
    bound = np.hypot(gx, gz)
    k = min(64, bound.size)
    first = np.argpartition(bound, k - 1)[:k]
    best = float(segments_box_distance(p[first], q[first], x0, x1, top).min())
    rest = np.flatnonzero(bound < best)
    if rest.size:
        best = min(best, float(segments_box_distance(p[rest], q[rest], x0, x1, top).min()))
    return best
