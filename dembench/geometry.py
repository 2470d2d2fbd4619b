"""Convex polygon particles: validation, exact mass properties, shape tables.

Conventions used everywhere in dembench
---------------------------------------
* SI units; 2D quantities are per unit thickness (mass in kg/m, force in N/m,
  stiffness in N/m/m = Pa, energy in J/m).
* A *shape* is a convex polygon given by its vertices in a body frame whose
  origin is the polygon's centroid, counter-clockwise, with 3 to 12 vertices.
* A particle is (shape index, centroid position (2,), angle) ; its world vertices
  are ``position + R(angle) @ local_vertex``.
* Shape tables are padded arrays: ``local_vertices`` (S, MAX_VERTICES, 2) and
  ``n_vertices`` (S,), unused rows are zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .checks import check_range

MIN_VERTICES = 3
MAX_VERTICES = 12


class GeometryError(ValueError):
    """A vertex table that does not describe a valid convex polygon."""


def nearest_angle(angle: float, nominal: float) -> float:
    """The direction ``angle`` (deg, mod 180) written as the value nearest to ``nominal``."""
    return float(nominal + (angle - nominal + 90.0) % 180.0 - 90.0)


def signed_area(vertices: np.ndarray) -> float:
    """Signed area of a simple polygon (positive when counter-clockwise).

    Parameters
    ----------
    vertices : (n, 2) array, m
    """
    x, y = vertices[:, 0], vertices[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def polygon_centroid(vertices: np.ndarray) -> np.ndarray:
    """Area centroid of a simple polygon, shape (2,), m."""
    x, y = vertices[:, 0], vertices[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * np.sum(cross)
    return np.array([np.sum((x + xn) * cross), np.sum((y + yn) * cross)]) / (6.0 * area)


def polar_second_moment(vertices: np.ndarray) -> float:
    """Polar second moment of area about the origin, integral of |x|^2 dA, m^4.

    Multiplied by a density (kg/m^3) this is the moment of inertia per unit
    thickness (kg m^2 / m) about the origin; pass centred vertices to get it
    about the centroid.
    """
    x, y = vertices[:, 0], vertices[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    ixx = np.sum(cross * (y * y + y * yn + yn * yn)) / 12.0
    iyy = np.sum(cross * (x * x + x * xn + xn * xn)) / 12.0
    return float(ixx + iyy)


def validate_polygon(vertices, name: str = "vertices", fix_orientation: bool = True) -> np.ndarray:
    """Check a vertex table and return it counter-clockwise as float64.

    Parameters
    ----------
    vertices : array_like, shape (n, 2), m
        Polygon vertices in order, 3 <= n <= 12.
    name : str
        Name used in error messages.
    fix_orientation : bool
        Clockwise input is reversed to counter-clockwise when True (the
        default); rejected when False.

    Raises
    ------
    GeometryError
        For a wrong shape, non-finite values, fewer than 3 or more than 12
        vertices, (near-)zero area, repeated vertices, a non-convex or
        self-intersecting outline.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2:
        raise GeometryError(f"{name}: expected an array of shape (n, 2), got {v.shape}")
    n = v.shape[0]
    if not MIN_VERTICES <= n <= MAX_VERTICES:
        raise GeometryError(
            f"{name}: {n} vertices; allowed range is {MIN_VERTICES}..{MAX_VERTICES}")
    if not np.all(np.isfinite(v)):
        raise GeometryError(f"{name}: vertices must be finite")
    scale = float(np.max(np.ptp(v, axis=0)))
    if scale <= 0.0:
        raise GeometryError(f"{name}: all vertices coincide (zero area); area must be > 0")
    edges = np.roll(v, -1, axis=0) - v
    edge_len = np.hypot(edges[:, 0], edges[:, 1])
    if np.min(edge_len) <= 1e-12 * scale:
        k = int(np.argmin(edge_len))
        raise GeometryError(f"{name}: vertices {k} and {(k + 1) % n} coincide")
    area = signed_area(v)
    if abs(area) <= 1e-12 * scale * scale:
        nxt = np.roll(edges, -1, axis=0)
        turn = edges[:, 0] * nxt[:, 1] - edges[:, 1] * nxt[:, 0]
        if np.any(np.abs(turn) > 1e-12 * scale * scale):
            raise GeometryError(f"{name}: outline is self-intersecting (zero net area)")
        raise GeometryError(f"{name}: zero area ({area:.3e} m^2); area must be > 0")
    if area < 0.0:
        if not fix_orientation:
            raise GeometryError(f"{name}: vertices are clockwise; counter-clockwise required")
        v = v[::-1].copy()
        edges = np.roll(v, -1, axis=0) - v
    nxt = np.roll(edges, -1, axis=0)
    turn = edges[:, 0] * nxt[:, 1] - edges[:, 1] * nxt[:, 0]
    tol = 1e-12 * scale * scale
    if np.any(turn <= tol):
        k = int(np.argmin(turn))
        raise GeometryError(
            f"{name}: not strictly convex at vertex {(k + 1) % n} "
            f"(turn {turn[k]:.3e} m^2 must be > 0); only convex polygons are supported")
    # Consistent left turns with a total turning of one revolution rule out
    # self-intersecting (star-shaped) outlines, whose turning is 2*pi*k, k > 1.
    headings = np.arctan2(edges[:, 1], edges[:, 0])
    turning = np.mod(np.diff(np.append(headings, headings[0])), 2.0 * np.pi)
    if abs(np.sum(turning) - 2.0 * np.pi) > 1e-6:
        raise GeometryError(f"{name}: outline is self-intersecting")
    return v


def regular_polygon(n_vertices: int, circumradius: float = 1.0, angle: float = 0.0) -> np.ndarray:
    """Vertices (n, 2) of a regular polygon centred at the origin, counter-clockwise."""
    k = np.arange(n_vertices)
    a = angle + 2.0 * np.pi * k / n_vertices + np.pi / 2.0
    return circumradius * np.column_stack([np.cos(a), np.sin(a)])


def pentagon(size: float = 1.0, aspect_ratio: float = 1.0, irregularity: float = 0.0,
             rng: np.random.Generator | None = None) -> np.ndarray:
    """A convex pentagon with equivalent diameter ``size`` (m), centroid at the origin.

    Parameters
    ----------
    size : float
        Equivalent diameter sqrt(4 A / pi), m.
    aspect_ratio : float
        >= 1; the regular pentagon is stretched along x by sqrt(aspect) and
        squeezed along y by 1/sqrt(aspect), so its long axis is x.
    irregularity : float
        In [0, 0.5): each vertex angle is perturbed uniformly by up to this
        fraction of the regular angular spacing (needs ``rng``).
    rng : numpy Generator, optional
    """
    if size <= 0.0:
        raise GeometryError(f"size: {size} must be > 0")
    if aspect_ratio < 1.0:
        raise GeometryError(f"aspect_ratio: {aspect_ratio} must be >= 1")
    if not 0.0 <= irregularity < 0.5:
        raise GeometryError(f"irregularity: {irregularity} must be in [0, 0.5)")
    k = np.arange(5)
    a = 2.0 * np.pi * k / 5 + np.pi / 2.0
    if irregularity > 0.0:
        if rng is None:
            raise GeometryError("irregularity > 0 needs an rng")
        a = a + rng.uniform(-irregularity, irregularity, 5) * (2.0 * np.pi / 5)
    v = np.column_stack([np.cos(a) * np.sqrt(aspect_ratio), np.sin(a) / np.sqrt(aspect_ratio)])
    v -= polygon_centroid(v)
    v *= size / np.sqrt(4.0 * signed_area(v) / np.pi)
    return validate_polygon(v)


@dataclass(frozen=True)
class ShapeTable:
    """Padded table of validated convex shapes in their centroidal body frames.

    Attributes
    ----------
    local_vertices : (S, MAX_VERTICES, 2) float64, m
    n_vertices : (S,) int64
    area : (S,) float64, m^2
    polar_moment : (S,) float64, m^4, integral of |x|^2 dA about the centroid
    circumradius : (S,) float64, m, largest vertex distance from the centroid
    equivalent_diameter : (S,) float64, m, sqrt(4 A / pi)
    max_edge : (S,) float64, m, longest edge
    """

    local_vertices: np.ndarray
    n_vertices: np.ndarray
    area: np.ndarray
    polar_moment: np.ndarray
    circumradius: np.ndarray
    equivalent_diameter: np.ndarray
    max_edge: np.ndarray

    @classmethod
    def from_polygons(cls, polygons) -> "ShapeTable":
        """Validate polygons (each (n, 2)) and centre them on their centroids.

        The returned body frames have their origin at each polygon's centroid;
        the offset removed is not kept, so pass polygons in the frame you mean
        the particle position to refer to only if it is already centroidal.
        """
        polygons = list(polygons)
        if not polygons:
            raise GeometryError("polygons: at least one shape is required")
        s = len(polygons)
        local = np.zeros((s, MAX_VERTICES, 2))
        nv = np.zeros(s, dtype=np.int64)
        area = np.zeros(s)
        jp = np.zeros(s)
        rc = np.zeros(s)
        emax = np.zeros(s)
        for k, poly in enumerate(polygons):
            v = validate_polygon(poly, name=f"polygons[{k}]")
            v = v - polygon_centroid(v)
            n = v.shape[0]
            local[k, :n] = v
            nv[k] = n
            area[k] = signed_area(v)
            jp[k] = polar_second_moment(v)
            rc[k] = np.max(np.hypot(v[:, 0], v[:, 1]))
            e = np.roll(v, -1, axis=0) - v
            emax[k] = np.max(np.hypot(e[:, 0], e[:, 1]))
        return cls(local, nv, area, jp, rc, np.sqrt(4.0 * area / np.pi), emax)

    @property
    def n_shapes(self) -> int:
        return int(self.n_vertices.shape[0])

    def polygon(self, k: int) -> np.ndarray:
        """Vertices (n, 2) of shape ``k`` in its body frame."""
        return self.local_vertices[k, : self.n_vertices[k]].copy()


def pentagon_shape_table(n_shapes: int = 64, mean_size: float = 1e-3, size_range=(0.6, 1.4),
                         aspect_ratio: float = 1.4, rng: np.random.Generator | None = None,
                         irregularity: float = 0.08,
                         size_spread: float | None = None) -> ShapeTable:
    """A table of ``n_shapes`` random pentagons (``pentagon``): the one pentagon table builder.

    The defaults are the specimens' (``dembench.specimen``); the lattices of
    ``dembench.packing`` pass ``size_spread`` and ``irregularity=0``.

    Parameters
    ----------
    n_shapes : int >= 1
    mean_size : float, m
        Mean equivalent diameter.
    size_range : (low, high), 0 < low <= high
        Equivalent diameters uniform in mean_size * [low, high).
    aspect_ratio : float >= 1, or (low, high) with 1 <= low <= high
        Every shape is stretched along its body x axis (its long axis); by an
        aspect uniform in [low, high) drawn per shape for a pair.
    rng : numpy Generator, optional
        Default ``default_rng(0)``. With one aspect ratio the sizes are drawn
        first, then each shape's vertex perturbations (none when ``irregularity``
        is 0); with a pair, shape by shape its size, aspect and perturbations (the
        order of ``dembench.measure.synthetic.pentagon_shapes``).
    irregularity : float in [0, 0.5)
        See ``pentagon``: no two shapes are alike when it is > 0.
    size_spread : float in [0, 1), optional
        Replaces ``size_range``: diameters mean_size (1 + size_spread u), u uniform
        in [-1, 1). The distribution of size_range = (1 - s, 1 + s), but the two
        draws round differently, and the packings (and the reference trajectories
        stored in tests/) have always used this one.
    """
    n_shapes = check_range("n_shapes", n_shapes, 1, integer=True)
    check_range("mean_size", mean_size, 0.0, low_open=True)
    rng = np.random.default_rng(0) if rng is None else rng
    if size_spread is not None:
        check_range("size_spread", size_spread, 0.0, 1.0, high_open=True)

        def sizes(n=None):
            return mean_size * (1.0 + size_spread * rng.uniform(-1.0, 1.0, n))
    else:
        lo, hi = size_range
        check_range("size_range[0]", lo, 0.0, low_open=True)
        check_range("size_range[1]", hi, lo)

        def sizes(n=None):
            return mean_size * rng.uniform(lo, hi, n)
    if np.ndim(aspect_ratio) == 0:
        check_range("aspect_ratio", aspect_ratio, 1.0)
        polys = [pentagon(s, aspect_ratio, irregularity, rng) for s in sizes(n_shapes)]
    else:
        a_lo, a_hi = aspect_ratio
        check_range("aspect_ratio[0]", a_lo, 1.0)
        check_range("aspect_ratio[1]", a_hi, a_lo)
        polys = [pentagon(sizes(), rng.uniform(a_lo, a_hi), irregularity, rng)
                 for _ in range(n_shapes)]
    return ShapeTable.from_polygons(polys)


def world_vertices(local_vertices: np.ndarray, n_vertices: np.ndarray, shape_index: np.ndarray,
                   positions: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """World-frame vertices of every particle.

    Parameters
    ----------
    local_vertices : (S, V, 2) body-frame vertices, m
    n_vertices : (S,) vertex counts
    shape_index : (N,) shape of each particle
    positions : (N, 2) centroids, m
    angles : (N,) rad, counter-clockwise

    Returns
    -------
    (N, V, 2) array, m; rows past a particle's vertex count repeat its last
    vertex so that padded rows never widen bounding boxes.
    """
    lv = local_vertices[shape_index]
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    out = np.empty_like(lv)
    out[..., 0] = positions[:, None, 0] + c * lv[..., 0] - s * lv[..., 1]
    out[..., 1] = positions[:, None, 1] + s * lv[..., 0] + c * lv[..., 1]
    nv = n_vertices[shape_index]
    idx = np.minimum(np.arange(lv.shape[1])[None, :], nv[:, None] - 1)
    return np.take_along_axis(out, idx[..., None], axis=1)
