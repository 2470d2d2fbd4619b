"""Overlap of convex polygons by clipping, and the chord that carries the contact force.

The overlap boundary of two convex polygons P and Q alternates between chains of
P's boundary inside Q and chains of Q's boundary inside P. Walking P
counter-clockwise, its boundary *enters* Q at points E_k and *leaves* at L_k;
usually there is one of each and the chord AB of the energy-conserving contact
theory is the segment E-L, but near vertex-vertex contacts there can be more.

With U = w(S) the force on Q is -w'(S) dS/dx_Q, and dS/dx_Q is the integral of
Q's outward normal along its chains inside P; a chain from L_k to E_(k+1)
contributes rot(-90)(E_(k+1) - L_k), so dS/dx_Q = rot(-90)(sum E - sum L), the
chord's normal times its length for a single chain. The rotational derivative is
-(sum |E - c|^2 - sum |L - c|^2) / 2 about a point c; both together fix a line
of action, and the force is applied at the point of that line nearest to the
mean crossing point -- for a single chain, the chord's midpoint (applying it at
the overlap centroid instead would create energy).

Both chains are clipped segment by segment (Cyrus-Beck against the other polygon's
half-planes) and their shoelace terms summed, which gives area and centroid of the
overlap without building the overlap polygon. Points exactly on the other boundary
count as inside for P's edges and as outside for Q's, so a shared collinear edge is
counted once.

Each vertex is tested against each plane of the other polygon once, and the results
kept as bits: an edge with both ends outside one plane is rejected without
arithmetic, and only the planes that one end is outside of can cut it. The clip of a
segment does not depend on the order of its planes (the interval is the largest
entering and the smallest leaving parameter), so this gives bitwise the values of
clipping every edge against every plane.
"""

from __future__ import annotations

import numpy as np

from .._numba import njit, njit_inline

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


@njit_inline
def _vertex_outside_bits(x, y, normals, offsets, n_planes, closed):
    """Bit k set when point (x, y) is outside plane k of a convex region (int64).

    Polygons have at most ``geometry.MAX_VERTICES`` (12) edges, so the bits fit.

    A point within rounding error of a boundary line is *on* it; ``closed`` decides
    whether such points count as inside. Without that tolerance an edge lying on the
    other polygon's edge would be cut at a parameter made of rounding noise. The bits
    are or-ed in without a branch: which side a vertex lies on is not predictable.
    """
    bits = 0
    for k in range(n_planes):
        nx = normals[k, 0]
        ny = normals[k, 1]
        h = offsets[k]
        f = (nx * x + ny * y) - h
        tol = ROUNDING * (abs(nx * x) + abs(ny * y) + abs(h))
        out = (f > tol) if closed else (f >= -tol)
        bits |= np.int64(out) << k
    return bits


@njit_inline
def _outside_bits(v, i, normals, offsets, n_planes, closed):
    """``_vertex_outside_bits`` of vertex i of polygon v."""
    if n_planes == 5:
        # the paper's pentagons: the same tests in a loop the compiler unrolls
        return _vertex_outside_bits(v[i, 0], v[i, 1], normals, offsets, 5, closed)
    return _vertex_outside_bits(v[i, 0], v[i, 1], normals, offsets, n_planes, closed)


@njit
def _clip_polygon_edge(v, a, nv, out_a, out_b, normals, offsets):
    """Edge a of polygon v clipped to a convex region: (inside, t0, t1, p1x, p1y, p2x, p2y).

    ``out_a``, ``out_b``: the ``_outside_bits`` of the edge's ends. Only planes that
    one end is outside of can cut the edge; [t0, t1] is the parameter interval inside.
    """
    b = a + 1 if a + 1 < nv else 0
    ax = v[a, 0]
    ay = v[a, 1]
    bx = v[b, 0]
    by = v[b, 1]
    if out_a & out_b:
        return False, 0.0, 0.0, ax, ay, ax, ay
    t0 = 0.0
    t1 = 1.0
    cut = out_a | out_b
    k = 0
    while cut:
        if cut & 1:
            nx = normals[k, 0]
            ny = normals[k, 1]
            h = offsets[k]
            fa = (nx * ax + ny * ay) - h
            fb = (nx * bx + ny * by) - h
            if out_a & (1 << k):
                t = fa / (fa - fb) if fa != fb else 0.0
                if t > t0:
                    t0 = t
            else:
                t = fa / (fa - fb) if fa != fb else 1.0
                if t < t1:
                    t1 = t
        cut >>= 1
        k += 1
    if t0 >= t1:
        return False, 0.0, 0.0, ax, ay, ax, ay
    dx = bx - ax
    dy = by - ay
    return True, t0, t1, ax + t0 * dx, ay + t0 * dy, ax + t1 * dx, ay + t1 * dy


@njit
def _shoelace_terms(p1x, p1y, p2x, p2y, ox, oy):
    """Twice the signed area of (o, p1, p2) and its first moments times 3, about o."""
    cr = (p1x - ox) * (p2y - oy) - (p2x - ox) * (p1y - oy)
    return cr, (p1x + p2x - 2.0 * ox) * cr, (p1y + p2y - 2.0 * oy) * cr


@njit
def _add_crossing(qx, qy, entering, c):
    """c with a boundary crossing added, relative to the first one (for precision).

    c = (p0x, p0y, n, sEx, sEy, sLx, sLy, qE, qL): the first crossing, the
    count, the sums of the entering and leaving points and of their squared
    distances from p0.
    """
    p0x, p0y, n, sex, sey, slx, sly, qe, ql = c
    if n == 0.0:
        p0x = qx
        p0y = qy
    rx = qx - p0x
    ry = qy - p0y
    n += 1.0
    if entering:
        sex += rx
        sey += ry
        qe += rx * rx + ry * ry
    else:
        slx += rx
        sly += ry
        ql += rx * rx + ry * ry
    return p0x, p0y, n, sex, sey, slx, sly, qe, ql


@njit
def _line_of_action(c):
    """(dx, dy, mx, my): d = sum E - sum L, and the point M where the force acts."""
    p0x, p0y, n, sex, sey, slx, sly, qe, ql = c
    dx = sex - slx
    dy = sey - sly
    if n == 0.0:
        return 0.0, 0.0, 0.0, 0.0
    # mean crossing point, relative to p0
    ax = (sex + slx) / n
    ay = (sey + sly) / n
    gx = dy
    gy = -dx
    g2 = gx * gx + gy * gy
    if g2 == 0.0:
        return dx, dy, p0x + ax, p0y + ay
    t0 = -0.5 * (qe - ql)                      # dS/dtheta about p0
    tm = t0 - (ax * gy - ay * gx)              # ... about the mean crossing point
    # M = mean + s * rot(+90)(g)/|g| with (M - mean) x g = tm  =>  s = -tm / |g|
    s = -tm / g2
    return dx, dy, p0x + ax - s * gy, p0y + ay + s * gx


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
    dx, dy : sum E - sum L of the points where P's boundary enters / leaves Q;
        dS/dx_Q = (dy, -dx), m
    mx, my : point of application of the contact force, m
    n_cross : number of boundary crossings (0 when one polygon contains the
        other or they are disjoint, else even)
    """
    area2 = 0.0
    sx = 0.0
    sy = 0.0
    # shoelace terms about a nearby origin: cross products of world coordinates
    # would cancel badly for overlaps far smaller than the distance to (0, 0)
    ox = vp[0, 0]
    oy = vp[0, 1]
    c = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    # Chain(s) of P inside Q. The previous edge's state tells whether a segment
    # starting at a vertex continues a chain or starts one, so the last edge is
    # clipped once ahead of the loop.
    out_first = _outside_bits(vp, 0, nq_normals, nq_offsets, nvq, True)
    out_a = _outside_bits(vp, nvp - 1, nq_normals, nq_offsets, nvq, True)
    ins, t0, t1, _, _, _, _ = _clip_polygon_edge(vp, nvp - 1, nvp, out_a, out_first,
                                                 nq_normals, nq_offsets)
    prev_ends_at_vertex = ins and t1 >= 1.0
    all_inside = True
    beyond = out_first
    out_a = out_first
    for a in range(nvp):
        out_b = out_first if a + 1 == nvp else _outside_bits(vp, a + 1, nq_normals, nq_offsets,
                                                             nvq, True)
        beyond &= out_b
        ins, t0, t1, p1x, p1y, p2x, p2y = _clip_polygon_edge(vp, a, nvp, out_a, out_b,
                                                             nq_normals, nq_offsets)
        out_a = out_b
        if ins:
            cr, cx, cy = _shoelace_terms(p1x, p1y, p2x, p2y, ox, oy)
            area2 += cr
            sx += cx
            sy += cy
            if t0 > 0.0 or not prev_ends_at_vertex:
                c = _add_crossing(p1x, p1y, True, c)
            if t1 < 1.0:
                c = _add_crossing(p2x, p2y, False, c)
            prev_ends_at_vertex = t1 >= 1.0
            all_inside = all_inside and t0 <= 0.0 and t1 >= 1.0
        else:
            prev_ends_at_vertex = False
            all_inside = False
    if beyond != 0:
        # P lies beyond one of Q's planes by more than the tolerance, so no point of
        # Q's boundary is inside P either
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0
    n_cross = int(c[2])
    if all_inside:
        n_cross = 0
    # Chains of Q inside P: only their area and centroid terms are needed.
    out_first = _outside_bits(vq, 0, np_normals, np_offsets, nvp, False)
    out_a = out_first
    for a in range(nvq):
        out_b = out_first if a + 1 == nvq else _outside_bits(vq, a + 1, np_normals, np_offsets,
                                                             nvp, False)
        ins, t0, t1, p1x, p1y, p2x, p2y = _clip_polygon_edge(vq, a, nvq, out_a, out_b,
                                                             np_normals, np_offsets)
        out_a = out_b
        if ins:
            cr, cx, cy = _shoelace_terms(p1x, p1y, p2x, p2y, ox, oy)
            area2 += cr
            sx += cx
            sy += cy
    area = 0.5 * area2
    if area <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0
    dx, dy, mx, my = _line_of_action(c)
    return area, ox + sx / (3.0 * area2), oy + sy / (3.0 * area2), dx, dy, mx, my, n_cross


@njit
def halfplane_overlap(verts, nv, wnx, wny, wh):
    """Overlap of a convex polygon with the solid half-plane {x : n . x < h}.

    The wall's solid lies on the side opposite to its unit normal n (n points
    into the domain). Returns (area, cx, cy, dx, dy, mx, my, n_cross) as
    ``polygon_overlap``; a convex polygon crosses a line twice, at E and L, so
    d = E - L lies on the wall line and M is the chord's midpoint.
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
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0
    return (area, sx / (3.0 * area2), sy / (3.0 * area2), ex - lx, ey - ly, 0.5 * (ex + lx),
            0.5 * (ey + ly), n_cross)


def overlap(p, q):
    """Overlap of two convex polygons given as (n, 2) CCW vertex arrays.

    Returns
    -------
    dict with ``area`` (m^2), ``centroid`` (2,), ``chord`` (2,): sum E - sum L
    of where P's boundary enters and leaves Q, ``point`` (2,): where the contact
    force acts, and ``n_cross``.
    """
    p = np.ascontiguousarray(p, dtype=np.float64)
    q = np.ascontiguousarray(q, dtype=np.float64)
    pn, po = np.empty_like(p), np.empty(len(p))
    qn, qo = np.empty_like(q), np.empty(len(q))
    edge_planes(p, len(p), pn, po)
    edge_planes(q, len(q), qn, qo)
    a, cx, cy, dx, dy, mx, my, nc = polygon_overlap(p, len(p), pn, po, q, len(q), qn, qo)
    return dict(area=a, centroid=np.array([cx, cy]), chord=np.array([dx, dy]),
                point=np.array([mx, my]), n_cross=int(nc))


def overlap_area_gradient(p, q, q_reference_point):
    """dS/dx_Q (2,) and dS/dtheta_Q of the overlap area S when Q moves rigidly.

    Q rotates about ``q_reference_point`` c. dS/dx_Q = rot(-90)(d) with d the
    chord vector, and dS/dtheta_Q = (M - c) x dS/dx_Q with M the point of
    application (see the module docstring).
    """
    o = overlap(p, q)
    d = o["chord"]
    grad = np.array([d[1], -d[0]])
    r = o["point"] - np.asarray(q_reference_point, dtype=np.float64)
    return grad, float(r[0] * grad[1] - r[1] * grad[0])
