"""Collision shapes projected on the sagittal (x-z) plane, as outlines that contain them.

For planner.urdf's outlines (paper §IV.A checks every leg outline against the safety
boundary, so an outline must contain the link, never cut into it): boxes are projected
exactly (the convex hull of their 8 corners); spheres, cylinders and capsules through
regular 16-gons circumscribing their circles (a projection keeps containment, so the hull
contains the shape; at most 1/cos(pi/16) - 1 = 2 % larger); meshes and convex shapes by their
vertices. The result is the convex hull of the points, counter-clockwise; a hull with more
than MAX_POINTS vertices is replaced by the polygon of SUPPORT_DIRECTIONS support lines
(every side touches the hull, so it contains it), which keeps the clearance checks cheap.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from planner.robot import Polyline

MAX_POINTS = 24  # hull vertices kept as they are (clearance checks cost grows with them)
SUPPORT_DIRECTIONS = 24  # sides of the circumscribed polygon that replaces a larger hull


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
    """The convex hull (counter-clockwise), or the circumscribed SUPPORT_DIRECTIONS-gon if it
    has more than MAX_POINTS vertices."""
    from scipy.spatial import ConvexHull

    pts = np.unique(np.round(points, 9), axis=0)
    hull = pts[ConvexHull(pts).vertices]
    if len(hull) > MAX_POINTS:
        n = SUPPORT_DIRECTIONS
        ang = 2 * np.pi * np.arange(n) / n
        normals = np.c_[np.cos(ang), np.sin(ang)]
        h = (hull @ normals.T).max(axis=0)
        # vertex between consecutive support lines i, i+1
        nxt = np.roll(np.arange(n), -1)
        a = np.stack([normals, normals[nxt]], axis=1)
        b = np.stack([h, h[nxt]], axis=1)
        hull = np.linalg.solve(a, b[..., None])[..., 0]
        # support lines meeting at one hull corner give coincident vertices: keep one
        keep = np.linalg.norm(hull - np.roll(hull, 1, axis=0), axis=1) > 1e-7
        hull = hull[keep]
    return tuple((float(x), float(z)) for x, z in hull)
