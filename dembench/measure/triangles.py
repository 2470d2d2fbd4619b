"""Reference triangles: sets of particle triples over which the velocity gradient is measured.

A reference triangle is three particle ids; its vertices are the particles'
centroids at the frame where it is evaluated. Triangles are independent of
each other, so a set may overlap, and (as in the paper) a set may be rebuilt at
every frame: no reference configuration is needed for rates.

Two builders are provided:

* :func:`delaunay_triangles` -- the Delaunay triangulation of the centroids;
  edge length about one particle diameter, a partition (no overlap).
* :func:`sized_triangles` -- near-equilateral triangles of a chosen size
  (in mean particle diameters), anchored at every particle, overlapping.

Both are passed through :func:`filter_triangles`, which rejects slender
triangles (minimum angle or condition number) and *counts* what it rejects.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np
import xarray as xr
from scipy.spatial import Delaunay, cKDTree

from dembench._numba import JIT
from ._common import MeasureError, as_index, as_points, check_scalar, da


@numba.njit(**JIT)
def _triangle_geometry(x, tri, area, centroid, min_angle, condition):
    """Signed area, centroid, smallest angle (rad) and shape condition number per triangle.

    The condition number is that of the edge matrix mapped onto the unit
    equilateral triangle, so it is 1 for an equilateral triangle of any size
    and orientation and grows without bound as the triangle flattens.
    """
    s3 = np.sqrt(3.0)
    for t in range(tri.shape[0]):
        a, b, c = tri[t, 0], tri[t, 1], tri[t, 2]
        e1x = x[b, 0] - x[a, 0]
        e1y = x[b, 1] - x[a, 1]
        e2x = x[c, 0] - x[a, 0]
        e2y = x[c, 1] - x[a, 1]
        det = e1x * e2y - e2x * e1y
        area[t] = 0.5 * det
        centroid[t, 0] = (x[a, 0] + x[b, 0] + x[c, 0]) / 3.0
        centroid[t, 1] = (x[a, 1] + x[b, 1] + x[c, 1]) / 3.0
        # M = E W^-1 with W = [[1, 1/2], [0, sqrt(3)/2]] the unit equilateral.
        m00 = e1x
        m10 = e1y
        m01 = (2.0 * e2x - e1x) / s3
        m11 = (2.0 * e2y - e1y) / s3
        fro2 = m00 * m00 + m01 * m01 + m10 * m10 + m11 * m11
        dm = abs(m00 * m11 - m01 * m10)
        if dm > 0.0:
            # sigma_max / sigma_min from the Frobenius norm and determinant.
            disc = max(fro2 * fro2 - 4.0 * dm * dm, 0.0)
            condition[t] = (fro2 + np.sqrt(disc)) / (2.0 * dm)
        else:
            condition[t] = np.inf
        ux, uy = x[b, 0] - x[a, 0], x[b, 1] - x[a, 1]
        vx, vy = x[c, 0] - x[b, 0], x[c, 1] - x[b, 1]
        wx, wy = x[a, 0] - x[c, 0], x[a, 1] - x[c, 1]
        cr = abs(det)
        # angle at each vertex = atan2(|cross|, -dot) of the two edges meeting there
        ang_a = np.arctan2(cr, -(wx * ux + wy * uy))
        ang_b = np.arctan2(cr, -(ux * vx + uy * vy))
        ang_c = np.arctan2(cr, -(vx * wx + vy * wy))
        min_angle[t] = min(ang_a, min(ang_b, ang_c))


def triangle_geometry(positions, triangles):
    """Area, centroid, minimum angle and condition number of each triangle.

    Parameters
    ----------
    positions : (N, 2) array, m
    triangles : (T, 3) int array of particle ids

    Returns
    -------
    xarray.Dataset with ``area`` (triangle) m^2 (signed, > 0 when CCW),
    ``centroid`` (triangle, xy) m, ``min_angle`` (triangle) deg and
    ``condition`` (triangle) (1 for equilateral).
    """
    x = as_points(positions, "positions")
    tri = as_index(triangles, "triangles", x.shape[0], (3,))
    return _geometry_dataset(x, tri)


def _geometry_arrays(x, tri):
    t = tri.shape[0]
    area = np.empty(t)
    cen = np.empty((t, 2))
    amin = np.empty(t)
    cond = np.empty(t)
    _triangle_geometry(x, tri, area, cen, amin, cond)
    return area, cen, np.degrees(amin), cond


def _geometry_dataset(x, tri):
    area, cen, amin, cond = _geometry_arrays(x, tri)
    return xr.Dataset({
        "area": da(area, ("triangle",), "m^2", "signed triangle area"),
        "centroid": da(cen, ("triangle", "xy"), "m", "triangle centroid"),
        "min_angle": da(amin, ("triangle",), "degree", "smallest interior angle"),
        "condition": da(cond, ("triangle",), "1", "condition number of the shape matrix "
                        "relative to the equilateral triangle"),
    })


@dataclass
class TriangleSet:
    """Accepted reference triangles and the count of those rejected, by reason.

    Attributes
    ----------
    triangles : (T, 3) int64
        Particle ids, counter-clockwise at the frame the set was built on.
    rejected : dict[str, int]
        Number of candidate triangles dropped for each reason
        (``"degenerate"``, ``"min_angle"``, ``"condition"``, ``"snap_distance"``,
        ``"duplicate"``).
    n_candidates : int
        Candidates examined before filtering.
    method : str
    """

    triangles: np.ndarray
    rejected: dict = field(default_factory=dict)
    n_candidates: int = 0
    method: str = ""

    def __len__(self) -> int:
        return int(self.triangles.shape[0])

    @property
    def n_rejected(self) -> int:
        return int(sum(self.rejected.values()))

    def to_dataarray(self) -> xr.DataArray:
        return xr.DataArray(self.triangles, dims=("triangle", "corner"),
                            attrs={"units": "1", "long_name": "particle ids of reference triangles",
                                   "method": self.method, "n_candidates": self.n_candidates,
                                   **{f"rejected_{k}": v for k, v in self.rejected.items()}})


def filter_triangles(positions, triangles, min_angle: float = 15.0,
                     max_condition: float | None = None) -> TriangleSet:
    """Drop slender or degenerate triangles and orient the rest counter-clockwise.

    Parameters
    ----------
    positions : (N, 2) array, m
    triangles : (T, 3) int array of particle ids
    min_angle : float, degree, in [0, 60)
        Triangles whose smallest interior angle is below this are rejected.
        The error of the velocity gradient from position/velocity noise grows
        like the condition number, which for a smallest angle a is of order
        1 / sin(a).
    max_condition : float >= 1, optional
        Also reject triangles whose condition number (1 for equilateral) exceeds this.

    Returns
    -------
    TriangleSet
    """
    x = as_points(positions, "positions")
    tri = as_index(triangles, "triangles", x.shape[0], (3,))
    check_scalar(min_angle, "min_angle", 0.0, 60.0, high_inclusive=False)
    if max_condition is not None:
        check_scalar(max_condition, "max_condition", 1.0)
    return _filter(x, tri, min_angle, max_condition, {}, tri.shape[0], "given")


def _filter(x, tri, min_angle, max_condition, rejected, n_candidates, method):
    rejected = dict(rejected)
    if tri.shape[0] == 0:
        return TriangleSet(tri.reshape(0, 3), rejected, n_candidates, method)
    distinct = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    area, _, amin, cond = _geometry_arrays(x, tri)
    scale2 = np.max(np.ptp(x, axis=0)) ** 2 if x.shape[0] else 1.0
    degenerate = ~distinct | (np.abs(area) <= 1e-14 * scale2) | ~np.isfinite(cond)
    rejected["degenerate"] = rejected.get("degenerate", 0) + int(degenerate.sum())
    keep = ~degenerate
    bad_angle = keep & (amin < min_angle)
    rejected["min_angle"] = rejected.get("min_angle", 0) + int(bad_angle.sum())
    keep &= ~bad_angle
    if max_condition is not None:
        bad_cond = keep & (cond > max_condition)
        rejected["condition"] = rejected.get("condition", 0) + int(bad_cond.sum())
        keep &= ~bad_cond
    out = tri[keep].copy()
    cw = area[keep] < 0.0
    out[cw, 1], out[cw, 2] = tri[keep][cw, 2], tri[keep][cw, 1]
    return TriangleSet(out, rejected, n_candidates, method)


def delaunay_triangles(positions, min_angle: float = 15.0,
                       max_condition: float | None = None) -> TriangleSet:
    """Delaunay triangulation of particle centroids, quality filtered.

    Slivers along the convex hull (where the specimen boundary is not convex)
    are the usual rejects.

    Parameters
    ----------
    positions : (N, 2) array, m, N >= 3
    min_angle, max_condition : see :func:`filter_triangles`

    Returns
    -------
    TriangleSet with ``method="delaunay"``
    """
    x = as_points(positions, "positions")
    if x.shape[0] < 3:
        raise MeasureError(f"positions: at least 3 particles are needed, got {x.shape[0]}")
    check_scalar(min_angle, "min_angle", 0.0, 60.0, high_inclusive=False)
    if max_condition is not None:
        check_scalar(max_condition, "max_condition", 1.0)
    tri = np.ascontiguousarray(Delaunay(x).simplices, dtype=np.int64)
    return _filter(x, tri, min_angle, max_condition, {}, tri.shape[0], "delaunay")


def sized_triangles(positions, size: float, particle_diameter: float,
                    per_particle: int = 2, orientation: float = 0.0,
                    snap_tolerance: float = 0.35, min_angle: float = 15.0,
                    max_condition: float | None = None) -> TriangleSet:
    """Overlapping near-equilateral triangles of a chosen edge length.

    Every particle anchors ``per_particle`` triangles. Triangle k anchored at
    particle a has target corners ``x_a + s e(phi_k)`` and
    ``x_a + s e(phi_k + 60 deg)`` with ``s = size * particle_diameter`` and
    ``phi_k = orientation + k * 360 deg / per_particle``; each target is
    replaced by the particle nearest to it. Candidates whose corner lies
    farther than ``snap_tolerance * s`` from its target (at free boundaries),
    duplicates and slender triangles are rejected and counted.

    Parameters
    ----------
    positions : (N, 2) array, m
    size : float, > 0
        Target edge length in mean particle diameters. Choose it smaller than
        the band width (the paper's requirement) but at least ~1, below which
        the triangles are just Delaunay triangles.
    particle_diameter : float, m, > 0
        Mean particle diameter used as the unit of ``size``.
    per_particle : int, 1..6
        Triangles anchored at each particle; 2 gives about 2 N triangles. A
        point then lies in about ``0.55 * per_particle * size**2 / (1 + e)`` of
        them (e the void ratio). On lattice-like packings, multiples of 3
        produce coinciding triangles (rejected as duplicates).
    orientation : float, rad
        Direction of the first edge.
    snap_tolerance : float, in (0, 1)
    min_angle, max_condition : see :func:`filter_triangles`

    Returns
    -------
    TriangleSet with ``method="sized"``
    """
    x = as_points(positions, "positions")
    if x.shape[0] < 3:
        raise MeasureError(f"positions: at least 3 particles are needed, got {x.shape[0]}")
    check_scalar(size, "size", 0.0, low_inclusive=False)
    check_scalar(particle_diameter, "particle_diameter", 0.0, low_inclusive=False)
    check_scalar(per_particle, "per_particle", 1, 6, integer=True)
    check_scalar(orientation, "orientation")
    check_scalar(snap_tolerance, "snap_tolerance", 0.0, 1.0, low_inclusive=False, high_inclusive=False)
    check_scalar(min_angle, "min_angle", 0.0, 60.0, high_inclusive=False)
    s = size * particle_diameter
    n = x.shape[0]
    tree = cKDTree(x)
    phi = orientation + 2.0 * np.pi * np.arange(int(per_particle)) / int(per_particle)
    anchors = np.repeat(np.arange(n), len(phi))
    ph = np.tile(phi, n)
    t1 = x[anchors] + s * np.column_stack([np.cos(ph), np.sin(ph)])
    t2 = x[anchors] + s * np.column_stack([np.cos(ph + np.pi / 3), np.sin(ph + np.pi / 3)])
    d1, j1 = tree.query(t1)
    d2, j2 = tree.query(t2)
    cand = np.column_stack([anchors, j1, j2]).astype(np.int64)
    rejected = {}
    far = (d1 > snap_tolerance * s) | (d2 > snap_tolerance * s)
    rejected["snap_distance"] = int(far.sum())
    cand = cand[~far]
    # identical triples arise when neighbouring anchors snap to the same corners
    key = np.sort(cand, axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    first = np.sort(first)
    rejected["duplicate"] = int(cand.shape[0] - first.shape[0])
    cand = np.ascontiguousarray(cand[first])
    return _filter(x, cand, min_angle, max_condition, rejected, n * len(phi), "sized")


def triangles_in_polygon(positions, triangles, polygon) -> np.ndarray:
    """Boolean (T,) mask of triangles whose centroid lies inside ``polygon`` ((K, 2), m)."""
    from .masks import points_in_polygon

    x = as_points(positions, "positions")
    tri = as_index(triangles, "triangles", x.shape[0], (3,))
    cen = (x[tri[:, 0]] + x[tri[:, 1]] + x[tri[:, 2]]) / 3.0
    return points_in_polygon(cen, polygon)
