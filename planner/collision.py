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

import numpy as np

from planner.kinematics import LegAngles, frame_point, leg_fk
from planner.problem import Boundary
from planner.robot import RobotModel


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


def _inside(p: np.ndarray, b: Boundary) -> np.ndarray:
    x, z = p[..., 0], p[..., 1]
    return (x > b.x0) & (x < b.x1) & (z < b.top) & (z > 0.0)


def segments_hit_box(p: np.ndarray, q: np.ndarray, b: Boundary) -> np.ndarray:
    """True where segment (p, q) [..., 2] crosses or lies in the boundary box."""
    o = box_corners(b)
    hit = _inside(p, b) | _inside(q, b)
    # o1-o2, o2-o3, o3-o4: the floor edge is left out, a leg cannot enter from below, and
    # a sole lying on the floor is collinear with it, which eq. 3 reports as a contact.
    for i in range(3):
        hit |= segments_intersect(p, q, o[i], o[i + 1])
    return hit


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


def leg_segments(robot: RobotModel, hip_x, hip_z, leg: LegAngles) -> LegSegments:
    """Outline segments of a leg in world coordinates (vectorised over samples).

    Every outline point is transformed once; segments index into those points."""
    knee, ankle = leg_fk(robot, hip_x, hip_z, leg)
    frames = (
        (hip_x, hip_z, leg.thigh, robot.outlines.thigh),
        (knee[0], knee[1], leg.shank, robot.outlines.shank),
        (ankle[0], ankle[1], leg.foot, robot.outlines.foot),
    )
    pts, starts, ends, ids, local = [], [], [], [], []
    base = 0
    for k, (ox, oz, phi, poly) in enumerate(frames):
        loc = np.asarray(poly, dtype=float)
        ox_, oz_, phi_ = (np.asarray(v, dtype=float)[..., None] for v in (ox, oz, phi))
        x, z = frame_point(ox_, oz_, phi_, loc[:, 0], loc[:, 1])
        pts.append(np.stack(np.broadcast_arrays(x, z), axis=-1))
        i, j = _outline_indices(poly)
        starts.append(i + base)
        ends.append(j + base)
        ids.append(np.full(i.size, k))
        local.append(loc)
        base += len(poly)
    allp = np.concatenate(pts, axis=-2)
    si, ei = np.concatenate(starts), np.concatenate(ends)
    allloc = np.concatenate(local)
    return LegSegments(
        allp[..., si, :], allp[..., ei, :], np.concatenate(ids), allloc[si], allloc[ei]
    )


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
