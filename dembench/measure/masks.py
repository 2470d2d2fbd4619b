"""Masks: polygons whose vertices are particles, so that they deform with the specimen.

A :class:`Mask` stores particle ids, not coordinates. At any frame its
polygon is the particles' centroids in order. It also stores two particle ids
on the band's centreline (``axis_ids``) whose connecting vector is the band
direction at that frame: a material line along the band, which in simple shear
along the band keeps its direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import shapely
from scipy.spatial import cKDTree

from dembench._numba import JIT
from dembench.geometry import signed_area
from ._common import MeasureError, as_points, check_scalar


@numba.njit(**JIT)
def _points_in_polygon(p, poly, out):
    """Even-odd crossing test with the half-open rule (a point on a shared edge belongs to one side)."""
    k = poly.shape[0]
    x0, y0, x1, y1 = poly[0, 0], poly[0, 1], poly[0, 0], poly[0, 1]
    for e in range(1, k):
        x0, x1 = min(x0, poly[e, 0]), max(x1, poly[e, 0])
        y0, y1 = min(y0, poly[e, 1]), max(y1, poly[e, 1])
    for i in range(p.shape[0]):
        px, py = p[i, 0], p[i, 1]
        inside = False
        if px < x0 or px > x1 or py < y0 or py > y1:
            out[i] = False
            continue
        for e in range(k):
            ax, ay = poly[e, 0], poly[e, 1]
            bx, by = poly[(e + 1) % k, 0], poly[(e + 1) % k, 1]
            if (ay <= py) != (by <= py):
                xc = ax + (py - ay) * (bx - ax) / (by - ay)
                if px < xc:
                    inside = not inside
        out[i] = inside


def points_in_polygon(points, polygon) -> np.ndarray:
    """Boolean (P,) array: which points lie inside a simple polygon (even-odd rule).

    Parameters
    ----------
    points : (P, 2) array, m
    polygon : (K, 2) array, m, K >= 3, either orientation, not closed
    """
    p = as_points(points, "points")
    poly = as_points(polygon, "polygon")
    if poly.shape[0] < 3:
        raise MeasureError(f"polygon: at least 3 vertices are needed, got {poly.shape[0]}")
    out = np.empty(p.shape[0], dtype=np.bool_)
    _points_in_polygon(p, poly, out)
    return out


def _dedupe_cycle(ids):
    """Drop consecutive repeats (cyclically) while keeping order."""
    out = []
    for i in ids:
        if not out or out[-1] != i:
            out.append(int(i))
    while len(out) > 1 and out[0] == out[-1]:
        out.pop()
    return out


@dataclass(frozen=True)
class Mask:
    """A polygon attached to particles.

    Attributes
    ----------
    particle_ids : (K,) int64
        Vertex particles in polygon order (K >= 3).
    axis_ids : (2,) int64
        Two particles whose connecting vector gives the band direction.
    name : str
    """

    particle_ids: np.ndarray
    axis_ids: np.ndarray
    name: str = "mask"

    def __post_init__(self):
        ids = np.asarray(self.particle_ids, dtype=np.int64)
        if ids.ndim != 1 or ids.shape[0] < 3:
            raise MeasureError(f"particle_ids: expected at least 3 vertex particles, got shape {ids.shape}")
        if len(set(ids.tolist())) != ids.shape[0]:
            raise MeasureError("particle_ids: a particle may be a vertex only once")
        ax = np.asarray(self.axis_ids, dtype=np.int64)
        if ax.shape != (2,) or ax[0] == ax[1]:
            raise MeasureError(f"axis_ids: expected two different particle ids, got {ax.tolist()}")
        object.__setattr__(self, "particle_ids", ids)
        object.__setattr__(self, "axis_ids", ax)

    def check(self, positions) -> np.ndarray:
        """``positions`` (N, 2), m, as float64; MeasureError if the mask names a particle >= N."""
        x = as_points(positions, "positions")
        n = x.shape[0]
        if self.particle_ids.max() >= n or self.axis_ids.max() >= n:
            raise MeasureError(f"positions: mask {self.name!r} refers to particle "
                               f"{max(self.particle_ids.max(), self.axis_ids.max())} but only {n} are given")
        return x

    def vertices(self, positions) -> np.ndarray:
        """(K, 2) polygon at the frame whose centroids are ``positions``, m."""
        return self.check(positions)[self.particle_ids].copy()

    def direction(self, positions) -> float:
        """Band direction angle (rad, in (-pi/2, pi/2]) at that frame."""
        x = self.check(positions)
        d = x[self.axis_ids[1]] - x[self.axis_ids[0]]
        a = float(np.arctan2(d[1], d[0]))
        return (a + np.pi / 2.0) % np.pi - np.pi / 2.0

    def area(self, positions) -> float:
        """Polygon area, m^2."""
        return abs(signed_area(self.vertices(positions)))

    def contains(self, points, positions) -> np.ndarray:
        """Boolean (P,) array of the ``points`` inside the mask at that frame."""
        return points_in_polygon(points, self.vertices(positions))

    def polygon(self, positions) -> shapely.Polygon:
        return shapely.Polygon(self.vertices(positions))

    def is_simple(self, positions) -> bool:
        """False once the deformed polygon self-intersects (its area is then ill-defined)."""
        return bool(self.polygon(positions).is_valid)

    @classmethod
    def from_polygon(cls, polygon, positions, name: str = "mask", axis=None) -> "Mask":
        """Attach a user polygon drawn at one frame to the particles nearest its vertices.

        Parameters
        ----------
        polygon : (K, 2) array, m, K >= 3
            Drawn on the configuration ``positions``.
        positions : (N, 2) array, m
            Centroids at the frame the polygon was drawn on.
        name : str
        axis : (2, 2) array, m, optional
            Two points on the band centreline; default: on the polygon's principal
            (long) axis through its centroid, spanning the middle half of its extent.

        Raises
        ------
        MeasureError
            If snapping merges vertices so that fewer than 3 distinct remain, or
            the snapped polygon self-intersects or has zero area.
        """
        poly = as_points(polygon, "polygon")
        if poly.shape[0] < 3:
            raise MeasureError(f"polygon: at least 3 vertices are needed, got {poly.shape[0]}")
        x = as_points(positions, "positions")
        tree = cKDTree(x)
        _, ids = tree.query(poly)
        ids = _dedupe_cycle(ids)
        if len(set(ids)) != len(ids):
            raise MeasureError("polygon: snapping to particles makes the polygon revisit a particle; "
                               "draw it with vertices at least one particle spacing apart")
        if len(ids) < 3:
            raise MeasureError("polygon: fewer than 3 distinct particles after snapping; "
                               "the polygon is too small for the particle spacing")
        snapped = x[ids]
        sp = shapely.Polygon(snapped)
        if not sp.is_valid or sp.area <= 0.0:
            raise MeasureError("polygon: the polygon snapped to particles self-intersects or has zero area")
        if axis is None:
            c = np.asarray(sp.centroid.coords[0])
            rel = poly - poly.mean(axis=0)
            w, vec = np.linalg.eigh(rel.T @ rel)
            t = vec[:, 1]
            half = 0.5 * np.ptp(poly @ t)
            axis = np.array([c - 0.5 * half * t, c + 0.5 * half * t])
        axis = as_points(axis, "axis", 2)
        axis_ids = _snap_axis(tree, x, axis)
        return cls(np.array(ids), axis_ids, name)

    @classmethod
    def from_band(cls, band, positions, length_fraction: float = 0.5, width_fraction: float = 0.6,
                  points_per_side: int = 4, name: str | None = None, position: float = 0.5) -> "Mask":
        """Propose a mask over the centre portion of a detected band.

        The mask is a rectangle centred on the band's centreline at
        ``position`` (0 = start, 1 = end, 0.5 = middle), ``length_fraction`` of
        the band's length long (so it stays away from the platens where the band
        meets them) and ``width_fraction`` of its width wide, with
        ``points_per_side`` vertices along each long side, snapped to the
        nearest particles. For the two arms of an X the middle is the crossing,
        where both bands act; put one mask on each side of it
        (e.g. ``position=0.2`` and ``0.8`` with ``length_fraction=0.25``) to
        measure a single band, or let :func:`band_masks` find the arms.

        Parameters
        ----------
        band : xarray.Dataset
            One band of :meth:`BandDetector.compute`'s result (``result.isel(band=k)``),
            with ``start``, ``end`` (xy) and ``width``.
        positions : (N, 2) array, m
            Centroids at the frame the band was detected on.
        length_fraction, width_fraction : float in (0, 1]
        points_per_side : int, >= 2
        name : str, optional
        position : float in [0, 1]
            Mask centre along the centreline; the mask must fit:
            ``length_fraction / 2 <= position <= 1 - length_fraction / 2``.
        """
        x = as_points(positions, "positions")
        check_scalar(length_fraction, "length_fraction", 0.0, 1.0, low_inclusive=False)
        check_scalar(width_fraction, "width_fraction", 0.0, 1.0, low_inclusive=False)
        check_scalar(points_per_side, "points_per_side", 2, 64, integer=True)
        check_scalar(position, "position", 0.5 * length_fraction, 1.0 - 0.5 * length_fraction)
        try:
            a = np.asarray(band["start"].values, dtype=np.float64)
            b = np.asarray(band["end"].values, dtype=np.float64)
            width = float(band["width"].values)
        except (KeyError, TypeError) as exc:
            raise MeasureError(f"band: expected one band with 'start', 'end', 'width' ({exc})") from None
        if a.shape != (2,) or b.shape != (2,):
            raise MeasureError("band: select a single band, e.g. bands.isel(band=0)")
        length = float(np.hypot(*(b - a)))
        if not np.isfinite(width) or width <= 0 or length <= 0:
            raise MeasureError(f"band: width {width} and length {length} must be > 0")
        t = (b - a) / length
        nrm = np.array([-t[1], t[0]])
        c = a + position * (b - a)
        hl = 0.5 * length_fraction * length
        hw = 0.5 * width_fraction * width
        s = np.linspace(-hl, hl, int(points_per_side))
        lower = c + s[:, None] * t - hw * nrm
        upper = c + s[::-1, None] * t + hw * nrm
        poly = np.vstack([lower, upper])
        if name is None:
            k = band["band"].values if "band" in band.coords else 0
            name = f"band{int(k)}"
        tree = cKDTree(x)
        _, ids = tree.query(poly)
        ids = _dedupe_cycle(ids)
        if len(set(ids)) != len(ids) or len(ids) < 3:
            raise MeasureError("band: the proposed mask is too narrow for the particle spacing; "
                               "increase width_fraction or reduce points_per_side")
        axis_ids = _snap_axis(tree, x, np.array([c - hl * t, c + hl * t]))
        m = cls(np.array(ids), axis_ids, name)
        if not m.is_simple(x):
            raise MeasureError("band: the snapped mask self-intersects; reduce points_per_side")
        return m


def _snap_axis(tree, x, axis):
    """Particles near the two axis points, preferring those closest to the axis line."""
    a, b = axis
    d = b - a
    length = float(np.hypot(*d))
    if length <= 0:
        raise MeasureError("axis: the two axis points coincide")
    t = d / length
    nrm = np.array([-t[1], t[0]])
    k = min(8, x.shape[0])
    ids = []
    for p in (a, b):
        dist, cand = tree.query(p, k=k)
        cand = np.atleast_1d(cand)
        dist = np.atleast_1d(dist)
        off = np.abs((x[cand] - a) @ nrm)
        # among the candidates within 1.5x the nearest distance, take the one on the line
        near = dist <= 1.5 * dist[0] + 1e-300
        ids.append(int(cand[near][np.argmin(off[near])]))
    if ids[0] == ids[1]:
        raise MeasureError("axis: both axis points snap to the same particle; the mask is too short")
    return np.array(ids, dtype=np.int64)


def band_masks(bands, positions, outline, mean_diameter: float, labels=None,
               width_fraction: float = 0.6, edge_margin: float = 1.5, vertex_spacing: float = 3.0,
               min_length: float = 3.0, min_mask_particles: int = 30,
               crossing_margin: float = 0.0) -> list:
    """Masks over the cores of detected bands, one per arm, away from crossings and edges.

    The rule (docs/local-measures.md, "Masks of a run"): each band's centreline
    is sampled every quarter diameter; a sample is usable when the mask's
    cross-section there (``width_fraction`` of the band width, centred on the
    line) lies inside the specimen outline shrunk by ``edge_margin`` diameters,
    and does not come closer than ``crossing_margin`` diameters to any other
    band's full width (its centreline +- half its width). Each run of usable
    samples at least ``min_length`` diameters long is one arm; the mask is
    the rectangle over it, with a vertex particle every ``vertex_spacing``
    diameters along both long sides (so it bends with the band) and its axis
    particles at the ends of the arm's centreline. An X thus gives two arms
    per band, one on each side of the crossing; a single band gives one.
    Masks holding fewer than ``min_mask_particles`` particle centroids are dropped.

    Parameters
    ----------
    bands : xarray.Dataset or mapping
        :meth:`BandDetector.compute` result (``start``, ``end``, ``width``).
    positions : (N, 2) array, m -- centroids at the frame the bands were detected on
    outline : (M, 2) array, m -- the specimen outline at that frame
    mean_diameter : float, m
    labels : sequence of str, optional -- band names (default "A", "B", ...)
    width_fraction : float in (0, 1]
    edge_margin, vertex_spacing, min_length : float, mean diameters
    min_mask_particles : int, >= 3
    crossing_margin : float, mean diameters, >= 0
        Clearance kept beyond the other bands' full width (0: the mask may
        touch the other band's edge).

    Returns
    -------
    list of (label, Mask); masks are named label + arm number ("A1", "A2", ...).
    """
    x = as_points(positions, "positions")
    ol = as_points(outline, "outline")
    d = check_scalar(mean_diameter, "mean_diameter", 0.0, low_inclusive=False)
    check_scalar(width_fraction, "width_fraction", 0.0, 1.0, low_inclusive=False)
    check_scalar(edge_margin, "edge_margin", 0.0)
    check_scalar(vertex_spacing, "vertex_spacing", 0.5)
    check_scalar(min_length, "min_length", 0.0)
    check_scalar(min_mask_particles, "min_mask_particles", 3, integer=True)
    clear = check_scalar(crossing_margin, "crossing_margin", 0.0) * d

    def get(name):
        v = bands[name]
        return np.asarray(getattr(v, "values", v), dtype=np.float64)

    width = get("width").reshape(-1)
    nb = width.shape[0]
    start, end = get("start").reshape(nb, 2), get("end").reshape(nb, 2)
    if labels is None:
        labels = [chr(ord("A") + k) for k in range(nb)]
    if len(labels) != nb:
        raise MeasureError(f"labels: expected {nb} band names, got {len(labels)}")
    region = shapely.Polygon(ol)
    if not region.is_valid:
        region = shapely.make_valid(region)
    region = region.buffer(-edge_margin * d)
    tree = cKDTree(x)
    span = float(np.max(np.ptp(ol, axis=0)))
    out = []
    for b in range(nb):
        if not np.isfinite(width[b]) or width[b] <= 0:
            continue
        t = end[b] - start[b]
        t = t / np.hypot(*t)
        nrm = np.array([-t[1], t[0]])
        c0 = 0.5 * (start[b] + end[b])
        hw = 0.5 * width_fraction * width[b]
        u = np.arange(-span, span, 0.25 * d)
        cen = c0 + u[:, None] * t
        lo, hi = cen - hw * nrm, cen + hw * nrm
        ok = np.ones(u.size, dtype=bool)
        for p in (lo, cen, hi):
            ok &= shapely.contains_xy(region, p[:, 0], p[:, 1])
        for o in range(nb):
            if o == b or not np.isfinite(width[o]):
                continue
            to = end[o] - start[o]
            to = to / np.hypot(*to)
            no = np.array([-to[1], to[0]])
            s_lo = (lo - start[o]) @ no
            s_hi = (hi - start[o]) @ no
            crosses = np.sign(s_lo) != np.sign(s_hi)
            near = np.minimum(np.abs(s_lo), np.abs(s_hi)) < 0.5 * width[o] + clear
            ok &= ~(crosses | near)
        arm = 0
        for r0, r1 in _runs(ok):
            u0, u1 = u[r0], u[r1 - 1]
            if u1 - u0 < min_length * d:
                continue
            n_side = max(2, int(np.ceil((u1 - u0) / (vertex_spacing * d))) + 1)
            s = np.linspace(u0, u1, n_side)
            lower = c0 + s[:, None] * t - hw * nrm
            upper = c0 + s[::-1, None] * t + hw * nrm
            _, ids = tree.query(np.vstack([lower, upper]))
            ids = _dedupe_cycle(ids)
            if len(set(ids)) != len(ids) or len(ids) < 3:
                continue
            name = f"{labels[b]}{arm + 1}"
            try:
                axis_ids = _snap_axis(tree, x, np.array([c0 + u0 * t, c0 + u1 * t]))
                mask = Mask(np.array(ids), axis_ids, name)
            except MeasureError:
                continue
            if not mask.is_simple(x) or mask.contains(x, x).sum() < min_mask_particles:
                continue
            out.append((str(labels[b]), mask))
            arm += 1
    return out


def _runs(flags):
    """(start, stop) index pairs of the runs of True in a boolean array."""
    f = np.concatenate([[False], np.asarray(flags, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(f.astype(np.int8)))
    return list(zip(edges[::2], edges[1::2]))
