"""Overlap of convex polygons by clipping, and the chord that carries the contact force.

For two convex polygons P and Q whose boundaries cross at two points, the overlap
boundary is a chain of P's boundary inside Q followed by a chain of Q's boundary
inside P. Walking P counter-clockwise, its boundary *enters* Q at E and *leaves*
at L; the chord AB of the energy-conserving contact theory is the segment E-L.

With U = w(S) the force on Q is -w'(S) dS/dx_Q, and dS/dx_Q is the integral of
Q's outward normal along its chain inside P, which for a chain running from L to
E equals rot(-90)(E - L): magnitude |EL|, perpendicular to the chord. Its torque
about any point equals that of the same force through the chord's midpoint, which
is why the force acts there (not at the overlap centroid).

Both chains are clipped segment by segment (Cyrus-Beck against the other polygon's
half-planes) and their shoelace terms summed, which gives area and centroid of the
overlap without building the overlap polygon. Points exactly on the other boundary
count as inside for P's edges and as outside for Q's, so a shared collinear edge is
counted once.
"""

from __future__ import annotations

import numpy as np

from .._numba import njit

ROUNDING = 1e-14
"""Relative size of a plane-test value below which a point is on the line."""


@njit
def edge_planes(verts, nv, normals, offsets):
    """Outward unit normals (nv, 2) and offsets (nv,) of a CCW polygon's edges.

    A point x is inside the polygon when normals[k] . x <= offsets[k] for all k.
    """
    for k in range(nv):
        k1 = k + 1 if k + 1 < nv else 0
        ex = verts[k1, 0] - verts[k, 0]
        ey = verts[k1, 1] - verts[k, 1]
        inv = 1.0 / np.sqrt(ex * ex + ey * ey)
        nx = ey * inv
        ny = -ex * inv
        normals[k, 0] = nx
        normals[k, 1] = ny
        offsets[k] = nx * verts[k, 0] + ny * verts[k, 1]


@njit
def _clip_edge(ax, ay, bx, by, normals, offsets, n_planes, closed):
    """Parameter interval [t0, t1] of segment a-b inside a convex region.

    Returns (t0, t1, inside). A point within rounding error of a boundary line
    is *on* it; ``closed`` decides whether such points count as inside. Without
    that tolerance an edge lying on the other polygon's edge would be cut at a
    parameter made of rounding noise.
    """
    t0 = 0.0
    t1 = 1.0
    for k in range(n_planes):
        nx = normals[k, 0]
        ny = normals[k, 1]
        h = offsets[k]
        pa = nx * ax + ny * ay
        pb = nx * bx + ny * by
        fa = pa - h
        fb = pb - h
        tol_a = ROUNDING * (abs(nx * ax) + abs(ny * ay) + abs(h))
        tol_b = ROUNDING * (abs(nx * bx) + abs(ny * by) + abs(h))
        if closed:
            out_a = fa > tol_a
            out_b = fb > tol_b
        else:
            out_a = fa >= -tol_a
            out_b = fb >= -tol_b
        if out_a and out_b:
            return 0.0, 0.0, False
        if out_a:
            t = fa / (fa - fb) if fa != fb else 0.0
            if t > t0:
                t0 = t
        elif out_b:
            t = fa / (fa - fb) if fa != fb else 1.0
            if t < t1:
                t1 = t
        if t0 >= t1:
            return 0.0, 0.0, False
    return t0, t1, True


@njit
def polygon_overlap(vp, nvp, np_normals, np_offsets, vq, nvq, nq_normals, nq_offsets):
    """Overlap of convex polygons P and Q.

    Parameters
    ----------
    vp, vq : (>= nv, 2) world vertices, CCW, m
    nvp, nvq : vertex counts
    np_normals, nq_normals : (>= nv, 2) outward unit edge normals
    np_offsets, nq_offsets : (>= nv,) edge offsets (see ``edge_planes``)

    Returns
    -------
    area : float, m^2 (0 when disjoint)
    cx, cy : overlap centroid, m (0 when disjoint)
    ex, ey, lx, ly : where P's boundary enters and leaves Q, m
    n_cross : number of boundary crossings found on P (2 for a proper contact;
        0 when one polygon contains the other or they are disjoint)
    """
    area2 = 0.0
    sx = 0.0
    sy = 0.0
    ex = 0.0
    ey = 0.0
    lx = 0.0
    ly = 0.0
    n_cross = 0
    # Chain of P inside Q. The previous edge's state is needed to tell whether a
    # segment starting at a vertex continues the chain or starts it, so the last
    # edge is clipped once ahead of the loop.
    a = nvp - 1
    t0, t1, ins = _clip_edge(vp[a, 0], vp[a, 1], vp[0, 0], vp[0, 1],
                             nq_normals, nq_offsets, nvq, True)
    prev_ends_at_vertex = ins and t1 >= 1.0
    for a in range(nvp):
        b = a + 1 if a + 1 < nvp else 0
        ax = vp[a, 0]
        ay = vp[a, 1]
        bx = vp[b, 0]
        by = vp[b, 1]
        t0, t1, ins = _clip_edge(ax, ay, bx, by, nq_normals, nq_offsets, nvq, True)
        if ins:
            dx = bx - ax
            dy = by - ay
            p1x = ax + t0 * dx
            p1y = ay + t0 * dy
            p2x = ax + t1 * dx
            p2y = ay + t1 * dy
            cr = p1x * p2y - p2x * p1y
            area2 += cr
            sx += (p1x + p2x) * cr
            sy += (p1y + p2y) * cr
            if t0 > 0.0 or not prev_ends_at_vertex:
                ex = p1x
                ey = p1y
                n_cross += 1
            if t1 < 1.0:
                lx = p2x
                ly = p2y
                n_cross += 1
            prev_ends_at_vertex = t1 >= 1.0
        else:
            prev_ends_at_vertex = False
    if n_cross == 1 and area2 > 0.0:
        # Every edge of P lies inside Q: the chain is closed, P is contained.
        n_cross = 0
    # Chain of Q inside P: only its area and centroid terms are needed.
    for a in range(nvq):
        b = a + 1 if a + 1 < nvq else 0
        ax = vq[a, 0]
        ay = vq[a, 1]
        bx = vq[b, 0]
        by = vq[b, 1]
        t0, t1, ins = _clip_edge(ax, ay, bx, by, np_normals, np_offsets, nvp, False)
        if ins:
            dx = bx - ax
            dy = by - ay
            p1x = ax + t0 * dx
            p1y = ay + t0 * dy
            p2x = ax + t1 * dx
            p2y = ay + t1 * dy
            cr = p1x * p2y - p2x * p1y
            area2 += cr
            sx += (p1x + p2x) * cr
            sy += (p1y + p2y) * cr
    area = 0.5 * area2
    if area <= 0.0:
        return 0.0, 0.0, 0.0, ex, ey, lx, ly, 0
    return area, sx / (3.0 * area2), sy / (3.0 * area2), ex, ey, lx, ly, n_cross


@njit
def halfplane_overlap(verts, nv, wnx, wny, wh):
    """Overlap of a convex polygon with the solid half-plane {x : n . x < h}.

    The wall's solid lies on the side opposite to its unit normal n (n points
    into the domain). Returns (area, cx, cy, ex, ey, lx, ly, n_cross) as
    ``polygon_overlap``; here E and L are where the polygon's boundary enters and
    leaves the wall solid, both on the wall line.
    """
    area2 = 0.0
    sx = 0.0
    sy = 0.0
    ex = 0.0
    ey = 0.0
    lx = 0.0
    ly = 0.0
    n_cross = 0
    # Overlap polygon = vertices with f < 0 plus the two line crossings, in order.
    fx0 = 0.0
    fy0 = 0.0
    have_first = False
    px = 0.0
    py = 0.0
    for a in range(nv):
        b = a + 1 if a + 1 < nv else 0
        ax = verts[a, 0]
        ay = verts[a, 1]
        bx = verts[b, 0]
        by = verts[b, 1]
        fa = wnx * ax + wny * ay - wh
        fb = wnx * bx + wny * by - wh
        a_in = fa < 0.0
        b_in = fb < 0.0
        # Points emitted for this edge: vertex a when inside, then a crossing.
        for emit in range(2):
            if emit == 0:
                if not a_in:
                    continue
                qx = ax
                qy = ay
            else:
                if a_in == b_in:
                    continue
                t = fa / (fa - fb)
                qx = ax + t * (bx - ax)
                qy = ay + t * (by - ay)
                if a_in:
                    lx = qx
                    ly = qy
                else:
                    ex = qx
                    ey = qy
                n_cross += 1
            if have_first:
                cr = px * qy - qx * py
                area2 += cr
                sx += (px + qx) * cr
                sy += (py + qy) * cr
            else:
                fx0 = qx
                fy0 = qy
                have_first = True
            px = qx
            py = qy
    if have_first:
        cr = px * fy0 - fx0 * py
        area2 += cr
        sx += (px + fx0) * cr
        sy += (py + fy0) * cr
    area = 0.5 * area2
    if area <= 0.0:
        return 0.0, 0.0, 0.0, ex, ey, lx, ly, 0
    return area, sx / (3.0 * area2), sy / (3.0 * area2), ex, ey, lx, ly, n_cross


def overlap(p, q):
    """Overlap of two convex polygons given as (n, 2) CCW vertex arrays.

    Returns
    -------
    dict with ``area`` (m^2), ``centroid`` (2,), ``enter`` and ``leave`` (2,):
    where P's boundary enters and leaves Q, and ``n_cross``.
    """
    p = np.ascontiguousarray(p, dtype=np.float64)
    q = np.ascontiguousarray(q, dtype=np.float64)
    pn, po = np.empty_like(p), np.empty(len(p))
    qn, qo = np.empty_like(q), np.empty(len(q))
    edge_planes(p, len(p), pn, po)
    edge_planes(q, len(q), qn, qo)
    a, cx, cy, ex, ey, lx, ly, nc = polygon_overlap(p, len(p), pn, po, q, len(q), qn, qo)
    return dict(area=a, centroid=np.array([cx, cy]), enter=np.array([ex, ey]),
                leave=np.array([lx, ly]), n_cross=int(nc))


def overlap_area_gradient(p, q, q_reference_point):
    """dS/dx_Q (2,) and dS/dtheta_Q of the overlap area S when Q moves rigidly.

    Q rotates about ``q_reference_point``. From the chord: dS/dx_Q = rot(-90)(E - L)
    and dS/dtheta_Q = -(|E - c|^2 - |L - c|^2) / 2 with c the reference point.
    """
    o = overlap(p, q)
    e, l_ = o["enter"], o["leave"]
    d = e - l_
    c = np.asarray(q_reference_point, dtype=np.float64)
    grad = np.array([d[1], -d[0]])
    dtheta = -0.5 * (np.sum((e - c) ** 2) - np.sum((l_ - c) ** 2))
    return grad, dtheta
