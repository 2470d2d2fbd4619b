"""Naive reference implementations the engine's contact geometry is compared against.

Slow and plain on purpose: shapely's polygon clipping for the overlap, central
finite differences of the overlap area for its derivatives. The verification
cases (``contact_geometry``) and the tests (through ``tests/reference.py``) use
these same functions.
"""

from __future__ import annotations

import numpy as np
import shapely.geometry as sg
from scipy.spatial import ConvexHull, QhullError

from ..engine.overlap import overlap


def random_convex_polygon(rng, n_max=12, scale=1.0, center=(0.0, 0.0)) -> np.ndarray:
    """A random convex polygon (n, 2), 3 <= n <= n_max: sorted random angles on a jittered ellipse.

    Counter-clockwise (the hull's order), vertices at ``scale`` x 0.6-1 from ``center``.
    """
    n = int(rng.integers(3, n_max + 1))
    while True:
        a = np.sort(rng.uniform(0.0, 2.0 * np.pi, n))
        r = scale * rng.uniform(0.6, 1.0, n)
        pts = np.column_stack([r * np.cos(a), r * np.sin(a)])
        try:
            hull = ConvexHull(pts)
        except QhullError:      # degenerate draws (collinear points) are redrawn
            continue
        poly = pts[hull.vertices] + np.asarray(center)
        if len(poly) >= 3:
            return poly


def shapely_overlap(p, q):
    """Intersection of two polygons by shapely: (area, centroid (2,), smaller polygon's area).

    The centroid is NaN for an empty intersection.
    """
    a, b = sg.Polygon(p), sg.Polygon(q)
    ref = a.intersection(b)
    centroid = np.array(ref.centroid.coords[0]) if not ref.is_empty else np.full(2, np.nan)
    return float(ref.area), centroid, float(min(a.area, b.area))


def moved_area(p, q0, centre, dx=0.0, dy=0.0, th=0.0) -> float:
    """Overlap area (``engine.overlap``) of ``p`` with ``q0`` turned by ``th`` and put at ``centre``.

    ``q0`` holds the second polygon's vertices relative to ``centre`` (m); the
    motion is a rotation by ``th`` (rad) about ``centre`` and a shift (dx, dy) (m).
    """
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    return overlap(p, q0 @ rot.T + centre + [dx, dy])["area"]


def area_gradient_fd(p, q0, centre, h, h_angle=None) -> np.ndarray:
    """Central differences (dS/dx, dS/dy, dS/dtheta) of ``moved_area`` at zero motion.

    Steps ``h`` (m) for the shifts and ``h_angle`` (rad, default ``h``) for the rotation.
    """
    ha = h if h_angle is None else h_angle

    def s(**kw):
        return moved_area(p, q0, centre, **kw)

    return np.array([(s(dx=h) - s(dx=-h)) / (2 * h), (s(dy=h) - s(dy=-h)) / (2 * h),
                     (s(th=ha) - s(th=-ha)) / (2 * ha)])
