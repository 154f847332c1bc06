"""Collision shapes projected on the sagittal (x-z) plane, as outlines that contain them.

For planner.robot.urdf's outlines (paper §IV.A checks every leg outline against the safety
boundary, so an outline must contain the link, never cut into it): boxes are projected
exactly (the convex hull of their 8 corners); spheres, cylinders and capsules through
regular 16-gons circumscribing their circles (a projection keeps containment, so the hull
contains the shape; at most 1/cos(pi/16) - 1 = 2 % larger); meshes and convex shapes by their
vertices. The result is the convex hull of the points, counter-clockwise; a hull with more
than MAX_POINTS vertices is simplified to MAX_POINTS by dropping, one at a time, the edge
whose removal (extending its neighbours until they meet) adds the least area: the result
still contains the hull, and keeps the clearance checks cheap.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planner.robot.model import Polyline

MAX_POINTS = 24  # hull vertices kept as they are (clearance checks cost grows with them)


def shape_points(shape: Any) -> np.ndarray | None:
    """Points (n, 3) in the shape's frame whose hull contains its projection."""
    import coal

    if isinstance(shape, coal.Box):
        hx, hy, hz = np.asarray(shape.halfSide)
        return np.array(
            [[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
        )
    ring = _ring(16)
    if isinstance(shape, coal.Sphere):
        r = shape.radius * ring
        # three great circles, circumscribed: their hull contains the sphere's projection on
        # any coordinate plane
        z0 = np.zeros(len(r))
        return np.vstack(
            [np.c_[r[:, 0], r[:, 1], z0], np.c_[r[:, 0], z0, r[:, 1]], np.c_[z0, r[:, 0], r[:, 1]]]
        )
    if isinstance(shape, coal.Cylinder | coal.Capsule):
        r, h = shape.radius, shape.halfLength
        caps = [np.c_[r * ring, np.full(len(ring), s * h)] for s in (-1, 1)]
        pts = np.vstack(caps)
        if isinstance(shape, coal.Capsule):
            # the hemispherical ends: the capsule lies within the hull of the end spheres
            sph = shape_points(coal.Sphere(r))
            assert sph is not None
            up = np.array([0.0, 0.0, h])
            pts = np.vstack([pts, sph + up, sph - up])
        return pts
    if isinstance(shape, coal.BVHModelBase | coal.ConvexBase):
        v = np.asarray(shape.vertices() if callable(shape.vertices) else shape.points())
        return v.reshape(-1, 3) if v.size else None
    return None  # planes, half-spaces, cones, ellipsoids: not read


def _ring(n: int) -> np.ndarray:
    """A regular n-gon circumscribing the unit circle (it contains the circle)."""
    a = 2 * np.pi * np.arange(n) / n
    return np.c_[np.cos(a), np.sin(a)] / math.cos(math.pi / n)


def hull(points: np.ndarray) -> Polyline:
    """The convex hull (counter-clockwise), simplified to at most MAX_POINTS vertices by
    :func:`enclosing_polygon` (it still contains every point)."""
    from scipy.spatial import ConvexHull

    pts = np.unique(np.round(points, 9), axis=0)
    poly = enclosing_polygon(pts[ConvexHull(pts).vertices], MAX_POINTS)
    return tuple((float(x), float(z)) for x, z in poly)


def enclosing_polygon(poly: np.ndarray, k: int) -> np.ndarray:
    """A convex polygon of at most ``k`` vertices containing the convex ``poly`` (n, 2),
    counter-clockwise: repeatedly drop the edge whose removal adds the least area, extending
    its two neighbouring edges until they meet (the classic enclosing simplification; every
    step only adds area, so the result contains the original)."""
    p = [np.asarray(v, dtype=float) for v in poly]
    while len(p) > k:
        n = len(p)
        best, best_area, best_point = -1, math.inf, None
        for i in range(n):
            a0, a1, b0, b1 = p[i - 1], p[i], p[(i + 1) % n], p[(i + 2) % n]
            d1, d2 = a1 - a0, b1 - b0
            den = d1[0] * d2[1] - d1[1] * d2[0]
            if den <= 1e-15:  # the neighbours do not meet beyond the edge
                continue
            t = ((b0[0] - a1[0]) * d2[1] - (b0[1] - a1[1]) * d2[0]) / den
            if t < 0.0:
                continue
            q = a1 + t * d1
            e1, e2 = b0 - a1, q - a1
            area = 0.5 * abs(e1[0] * e2[1] - e1[1] * e2[0])
            if area < best_area:
                best, best_area, best_point = i, area, q
        if best_point is None:  # cannot happen for a convex polygon of more than 4 vertices
            break
        p[best] = best_point
        del p[(best + 1) % n]
    return np.asarray(p)
