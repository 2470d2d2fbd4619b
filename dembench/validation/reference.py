"""Naive reference implementations the engine's contact geometry is compared against.

Slow and plain on purpose: shapely's polygon clipping for the overlap, every edge
clipped against every plane of the other polygon in plain Python for the engine's
clipping (which skips the tests it can prove unneeded), central finite differences of
the overlap area for its derivatives. The verification
cases (``contact_geometry``) and the contact tests (``tests/engine/test_contact.py``)
import these same functions from here.
"""

from __future__ import annotations

import numpy as np
import shapely.geometry as sg
from scipy.spatial import ConvexHull, QhullError

from ..engine.overlap import ROUNDING, edge_planes, overlap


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


def _clip_segment(a, b, normals, offsets, closed):
    """Cyrus-Beck: parameter interval (t0, t1) of segment a-b inside every plane, or None.

    The engine's rule for points on a line (within ``ROUNDING`` of it): inside when
    ``closed``, outside otherwise.
    """
    t0, t1 = 0.0, 1.0
    for (nx, ny), h in zip(normals.tolist(), offsets.tolist()):
        fa = (nx * a[0] + ny * a[1]) - h
        fb = (nx * b[0] + ny * b[1]) - h
        tol_a = ROUNDING * (abs(nx * a[0]) + abs(ny * a[1]) + abs(h))
        tol_b = ROUNDING * (abs(nx * b[0]) + abs(ny * b[1]) + abs(h))
        out_a = fa > tol_a if closed else fa >= -tol_a
        out_b = fb > tol_b if closed else fb >= -tol_b
        if out_a and out_b:
            return None
        if out_a:
            t0 = max(t0, fa / (fa - fb) if fa != fb else 0.0)
        elif out_b:
            t1 = min(t1, fa / (fa - fb) if fa != fb else 1.0)
    return (t0, t1) if t0 < t1 else None


def clipped_overlap(p, q) -> dict:
    """``engine.overlap`` of convex CCW polygons p, q (each (n, 2)) by clipping every edge.

    The same arithmetic in the same order as the engine's for each quantity it keeps, so
    the results must be bitwise equal: area (m^2), centroid (2,), chord (2,) sum E - sum L,
    point (2,) where the force acts, n_cross.
    """
    p = np.ascontiguousarray(p, dtype=np.float64)
    q = np.ascontiguousarray(q, dtype=np.float64)
    planes = []
    for v in (p, q):
        normals, offsets = np.empty_like(v), np.empty(len(v))
        edge_planes(v, len(v), normals, offsets)
        planes.append((normals, offsets))
    ox, oy = p[0].tolist()
    area2 = sx = sy = 0.0
    crossings = []                  # (point, entering)

    def add_chain_segment(v, k, clip):
        nonlocal area2, sx, sy
        a, b = v[k].tolist(), v[(k + 1) % len(v)].tolist()
        dx, dy = b[0] - a[0], b[1] - a[1]
        t0, t1 = clip
        p1 = (a[0] + t0 * dx, a[1] + t0 * dy)
        p2 = (a[0] + t1 * dx, a[1] + t1 * dy)
        cr = (p1[0] - ox) * (p2[1] - oy) - (p2[0] - ox) * (p1[1] - oy)
        area2 += cr
        sx += (p1[0] + p2[0] - 2.0 * ox) * cr
        sy += (p1[1] + p2[1] - 2.0 * oy) * cr
        return p1, p2

    n = len(p)
    clips = [_clip_segment(p[k], p[(k + 1) % n], *planes[1], closed=True) for k in range(n)]
    for k, clip in enumerate(clips):
        if clip is None:
            continue
        p1, p2 = add_chain_segment(p, k, clip)
        before = clips[k - 1]
        if clip[0] > 0.0 or before is None or before[1] < 1.0:
            crossings.append((p1, True))
        if clip[1] < 1.0:
            crossings.append((p2, False))
    all_inside = all(c is not None and c[0] <= 0.0 and c[1] >= 1.0 for c in clips)
    for k in range(len(q)):
        clip = _clip_segment(q[k], q[(k + 1) % len(q)], *planes[0], closed=False)
        if clip is not None:
            add_chain_segment(q, k, clip)
    area = 0.5 * area2
    if area <= 0.0:
        return dict(area=0.0, centroid=np.zeros(2), chord=np.zeros(2), point=np.zeros(2),
                    n_cross=0)
    # crossings relative to the first one, summed in the order met, as the engine does
    x0, y0 = crossings[0][0] if crossings else (0.0, 0.0)
    se = [0.0, 0.0]
    sl = [0.0, 0.0]
    qe = ql = 0.0
    for (x, y), entering in crossings:
        rx, ry = x - x0, y - y0
        s = se if entering else sl
        s[0] += rx
        s[1] += ry
        if entering:
            qe += rx * rx + ry * ry
        else:
            ql += rx * rx + ry * ry
    m = float(len(crossings))
    dx, dy = se[0] - sl[0], se[1] - sl[1]
    if m == 0.0:
        point = (0.0, 0.0)
    else:
        ax, ay = (se[0] + sl[0]) / m, (se[1] + sl[1]) / m
        gx, gy = dy, -dx
        g2 = gx * gx + gy * gy
        if g2 == 0.0:
            point = (x0 + ax, y0 + ay)
        else:
            tm = -0.5 * (qe - ql) - (ax * gy - ay * gx)
            t = -tm / g2
            point = (x0 + ax - t * gy, y0 + ay + t * gx)
    return dict(area=area, centroid=np.array([ox + sx / (3.0 * area2), oy + sy / (3.0 * area2)]),
                chord=np.array([dx, dy]), point=np.array(point),
                n_cross=0 if all_inside else len(crossings))
