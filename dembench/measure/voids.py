"""Void ratio inside masks: rasterization (the paper's method) and exact clipping.

Raster: the region is sampled on a square pixel grid (pixel size
``h = d_mean / pixels_per_diameter``); a pixel is solid when its centre lies
inside any particle (so overlapping particles are counted once) and belongs
to a polygon when its centre lies inside it (even-odd rule). The void ratio is
void pixels / solid pixels among the polygon's pixels. Its error comes from the
pixels cut by particle and mask outlines and falls roughly as 1/resolution;
docs/local-measures.md tabulates it, measured against exact clipping.

Exact: the solid area inside the mask is ``sum_p area(p & mask)`` minus the
pairwise overlaps ``area(p & q & mask)`` of touching particles
(inclusion-exclusion to second order, exact unless three particles share a
point; the few triple overlaps of a real packing change e by ~6e-8), or
the area of the union (``overlaps="union"``, exact but slower). Particles wholly
inside contribute their tabulated area; only those crossing the outline are
clipped (shapely).

Eq. (4) of the paper, :func:`void_partition`: with band region B (union of the
masks) inside the specimen region S and R = S \\ B,

    e = V_void(S) / V_solid(S),  e_s = V_void(B) / V_solid(B),  e_r = V_void(R) / V_solid(R),
    alpha = V_solid(B) / V_solid(S)

makes ``e = alpha e_s + (1 - alpha) e_r`` an identity (void and solid volumes
are additive over B and R). The paper's alpha is the band's share of the
*total* (solid + void) volume in the reference state; the two agree when the
reference state is homogeneous (e_s(0) = e_r(0)) and the solid inside the mask
is conserved. Both are reported (``alpha`` and ``alpha_volume``).
"""

from __future__ import annotations

import numba
import numpy as np
import shapely
import xarray as xr

from dembench._numba import JIT, PARALLEL_JIT
from dembench.geometry import signed_area, world_vertices
from ._common import MeasureError, as_index, as_points, as_vector, check_choice, check_scalar, da


# --------------------------------------------------------------------------- raster kernels

@numba.njit(**JIT)
def _fill_convex(verts, n, x0, ystrip, h, nx, ny, buf, bit):
    """Set ``bit`` in pixels of rows [0, ny) of the strip whose centres are inside a convex polygon."""
    ymin = verts[0, 1]
    ymax = verts[0, 1]
    for e in range(1, n):
        ymin = min(ymin, verts[e, 1])
        ymax = max(ymax, verts[e, 1])
    j0 = max(0, int(np.ceil((ymin - ystrip) / h - 0.5)))
    j1 = min(ny - 1, int(np.floor((ymax - ystrip) / h - 0.5)))
    for j in range(j0, j1 + 1):
        yc = ystrip + (j + 0.5) * h
        xl = np.inf
        xr = -np.inf
        for e in range(n):
            ax, ay = verts[e, 0], verts[e, 1]
            f = e + 1 if e + 1 < n else 0
            bx, by = verts[f, 0], verts[f, 1]
            if (ay <= yc) != (by <= yc):
                xc = ax + (yc - ay) * (bx - ax) / (by - ay)
                xl = min(xl, xc)
                xr = max(xr, xc)
        if xl <= xr:
            i0 = max(0, int(np.ceil((xl - x0) / h - 0.5)))
            i1 = min(nx - 1, int(np.floor((xr - x0) / h - 0.5)))
            for i in range(i0, i1 + 1):
                buf[j, i] |= bit


@numba.njit(**JIT)
def _fill_polygon(poly, x0, ystrip, h, nx, ny, buf, bit, xs):
    """Set ``bit`` in pixels whose centres are inside a simple polygon (even-odd scanline)."""
    k = poly.shape[0]
    for j in range(ny):
        yc = ystrip + (j + 0.5) * h
        m = 0
        for e in range(k):
            ax, ay = poly[e, 0], poly[e, 1]
            f = e + 1 if e + 1 < k else 0
            bx, by = poly[f, 0], poly[f, 1]
            if (ay <= yc) != (by <= yc):
                xs[m] = ax + (yc - ay) * (bx - ax) / (by - ay)
                m += 1
        if m < 2:
            continue
        xs[:m].sort()
        for q in range(0, m - 1, 2):
            i0 = max(0, int(np.ceil((xs[q] - x0) / h - 0.5)))
            i1 = min(nx - 1, int(np.floor((xs[q + 1] - x0) / h - 0.5)))
            for i in range(i0, i1 + 1):
                buf[j, i] |= bit


@numba.njit(**PARALLEL_JIT)
def _raster_counts(verts, nv, pymin, pymax, polys, poly_start, poly_bit,
                   x0, y0, h, nx, ny, strip_rows, counts):
    """Histogram of pixel labels over the grid, strip by strip (bit 0 = solid).

    ``counts[s, label]`` is filled per strip so threads never share a row;
    the caller sums over strips.
    """
    n_strips = (ny + strip_rows - 1) // strip_rows
    kmax = 2
    for g in range(poly_start.shape[0] - 1):
        kmax = max(kmax, poly_start[g + 1] - poly_start[g])
    for s in numba.prange(n_strips):
        r0 = s * strip_rows
        rows = min(strip_rows, ny - r0)
        ystrip = y0 + r0 * h
        ytop = ystrip + rows * h
        buf = np.zeros((rows, nx), dtype=np.uint8)
        xs = np.empty(kmax + 2)
        for g in range(poly_start.shape[0] - 1):
            _fill_polygon(polys[poly_start[g]:poly_start[g + 1]], x0, ystrip, h, nx, rows,
                          buf, np.uint8(poly_bit[g]), xs)
        for p in range(verts.shape[0]):
            if pymax[p] < ystrip or pymin[p] > ytop:
                continue
            _fill_convex(verts[p], nv[p], x0, ystrip, h, nx, rows, buf, np.uint8(1))
        hist = np.zeros(256, dtype=np.int64)
        for j in range(rows):
            row = buf[j]
            for i in range(nx):
                hist[row[i]] += 1
        for b in range(counts.shape[1]):
            counts[s, b] = hist[b]


def _particle_vertices(shapes, positions, angles):
    local_vertices, n_vertices, shape_index = shapes
    return world_vertices(local_vertices, n_vertices, shape_index, positions, angles), \
        n_vertices[shape_index].astype(np.int64)


def _check_shapes(local_vertices, n_vertices, shape_index, n):
    lv = np.ascontiguousarray(local_vertices, dtype=np.float64)
    if lv.ndim != 3 or lv.shape[2] != 2:
        raise MeasureError(f"local_vertices: expected shape (S, V, 2), got {lv.shape}")
    nv = np.ascontiguousarray(n_vertices, dtype=np.int64)
    if nv.shape != (lv.shape[0],) or nv.min() < 3 or nv.max() > lv.shape[1]:
        raise MeasureError(f"n_vertices: expected shape ({lv.shape[0]},) with values in 3..{lv.shape[1]}")
    si = as_index(shape_index, "shape_index", lv.shape[0])
    if si.shape[0] != n:
        raise MeasureError(f"shape_index: expected {n} values, got {si.shape[0]}")
    return lv, nv, si


def _polygon_list(polygons, name):
    if isinstance(polygons, np.ndarray) and polygons.ndim == 2:
        polygons = [polygons]
    out = []
    for k, poly in enumerate(polygons):
        p = as_points(poly, f"{name}[{k}]")
        if p.shape[0] < 3:
            raise MeasureError(f"{name}[{k}]: at least 3 vertices are needed, got {p.shape[0]}")
        out.append(p)
    if not out:
        raise MeasureError(f"{name}: at least one polygon is needed")
    return out


def rasterize_counts(vertices, n_vertices_per_particle, groups, pixel_size, bounds,
                     strip_rows: int = 256) -> np.ndarray:
    """Count pixels by label over a region (low-level; see :func:`raster_void_ratio`).

    Parameters
    ----------
    vertices : (N, V, 2) world vertices of the particles, m
    n_vertices_per_particle : (N,) int
    groups : list of lists of (K, 2) polygons; group g sets label bit g+1 on
        pixels inside any of its polygons (max 7 groups)
    pixel_size : float, m
    bounds : (xmin, ymin, xmax, ymax), m

    Returns
    -------
    (2 ** (len(groups) + 1),) int64 counts of each label (bit 0 = solid).
    """
    if len(groups) > 7:
        raise MeasureError("groups: at most 7 polygon groups")
    x0, y0, x1, y1 = (float(b) for b in bounds)
    h = float(pixel_size)
    nx = max(1, int(np.ceil((x1 - x0) / h)))
    ny = max(1, int(np.ceil((y1 - y0) / h)))
    if nx * ny > 2_000_000_000:
        raise MeasureError(f"pixels_per_diameter: the grid would have {nx * ny} pixels; reduce it")
    polys, starts, bits = [], [0], []
    for g, group in enumerate(groups):
        for poly in group:
            polys.append(poly)
            starts.append(starts[-1] + poly.shape[0])
            bits.append(1 << (g + 1))
    polys = np.ascontiguousarray(np.vstack(polys) if polys else np.zeros((0, 2)))
    starts = np.asarray(starts, dtype=np.int64)
    bits = np.asarray(bits, dtype=np.int64)
    verts = np.ascontiguousarray(vertices, dtype=np.float64)
    nvp = np.ascontiguousarray(n_vertices_per_particle, dtype=np.int64)
    pymin = verts[..., 1].min(axis=1) if verts.shape[0] else np.zeros(0)
    pymax = verts[..., 1].max(axis=1) if verts.shape[0] else np.zeros(0)
    n_strips = (ny + strip_rows - 1) // strip_rows
    counts = np.zeros((n_strips, 1 << (len(groups) + 1)), dtype=np.int64)
    _raster_counts(verts, nvp, pymin, pymax, polys, starts, bits, x0, y0, h, nx, ny,
                   int(strip_rows), counts)
    return counts.sum(axis=0)


def _select_near(verts, bounds, margin=0.0):
    x0, y0, x1, y1 = bounds
    vmin = verts.min(axis=1)
    vmax = verts.max(axis=1)
    return (vmax[:, 0] >= x0 - margin) & (vmin[:, 0] <= x1 + margin) & \
        (vmax[:, 1] >= y0 - margin) & (vmin[:, 1] <= y1 + margin)


def raster_void_ratio(positions, angles, shape_index, local_vertices, n_vertices, masks,
                      pixels_per_diameter: float = 40.0, particle_diameter: float | None = None
                      ) -> xr.Dataset:
    """Void ratio inside each mask polygon by rasterization.

    Parameters
    ----------
    positions : (N, 2) array, m
    angles : (N,) array, rad
    shape_index : (N,) int array
    local_vertices : (S, V, 2) array, m
    n_vertices : (S,) int array
    masks : (K, 2) array or list of them, m
        Polygons at this frame (e.g. ``Mask.vertices(positions)``).
    pixels_per_diameter : float, in [2, 2000]
        Pixels per mean particle diameter; a particle covers about
        ``pi/4 * pixels_per_diameter**2`` pixels (36 -> ~1000).
    particle_diameter : float, m, optional
        Mean equivalent diameter; default from the shapes of the particles.

    Returns
    -------
    xarray.Dataset over dim ``mask``: ``void_ratio``, ``solid_area``,
    ``void_area``, ``mask_area`` (pixel counts times pixel area, m^2) and
    ``solid_pixels``, ``void_pixels``.
    """
    x = as_points(positions, "positions")
    a = as_vector(angles, "angles", x.shape[0])
    lv, nv, si = _check_shapes(local_vertices, n_vertices, shape_index, x.shape[0])
    polys = _polygon_list(masks, "masks")
    check_scalar(pixels_per_diameter, "pixels_per_diameter", 2.0, 2000.0)
    d = _mean_diameter(lv, nv, si) if particle_diameter is None else check_scalar(
        particle_diameter, "particle_diameter", 0.0, low_inclusive=False)
    h = d / pixels_per_diameter
    verts, nvp = _particle_vertices((lv, nv, si), x, a)
    solid = np.zeros(len(polys))
    void = np.zeros(len(polys))
    for k, poly in enumerate(polys):
        b = (*poly.min(axis=0), *poly.max(axis=0))
        near = _select_near(verts, b)
        c = rasterize_counts(verts[near], nvp[near], [[poly]], h, b)
        solid[k] = c[3]
        void[k] = c[2]
    return _void_dataset(solid, void, h, "raster", pixels_per_diameter=pixels_per_diameter,
                         pixels_per_particle=np.pi / 4.0 * pixels_per_diameter ** 2)


def _void_dataset(solid_px, void_px, h, method, **attrs):
    pa = h * h
    solid = solid_px * pa
    void = void_px * pa
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.where(solid > 0, void / solid, np.nan)
    ds = xr.Dataset({
        "void_ratio": da(e, ("mask",), "1", "local void ratio (void / solid area)"),
        "solid_area": da(solid, ("mask",), "m^2", "solid area inside the mask"),
        "void_area": da(void, ("mask",), "m^2", "void area inside the mask"),
        "mask_area": da(solid + void, ("mask",), "m^2", "mask area"),
    }, attrs={"method": method, **attrs})
    if method == "raster":
        ds["solid_pixels"] = da(solid_px.astype(np.int64), ("mask",), "1", "solid pixels in the mask")
        ds["void_pixels"] = da(void_px.astype(np.int64), ("mask",), "1", "void pixels in the mask")
        ds.attrs["pixel_size"] = h
    return ds


def _mean_diameter(lv, nv, si):
    area = np.array([abs(signed_area(lv[s, :nv[s]])) for s in range(lv.shape[0])])
    return float(np.mean(np.sqrt(4.0 * area[si] / np.pi)))


def _shapely_particles(verts, nvp):
    out = np.empty(verts.shape[0], dtype=object)
    for n in np.unique(nvp):
        sel = np.flatnonzero(nvp == n)
        out[sel] = shapely.polygons(verts[sel, :n])
    return out


class ExactClipper:
    """Solid area of one frame's particles inside any number of regions, by polygon clipping.

    The particle polygons are built once; each :meth:`solid` call clips only
    the particles that cross the region's outline (those wholly inside count
    with their tabulated area). Overlaps of touching pairs are subtracted:
    ``sum_p area(p & R) - sum_{p<q} area(p & q & R)``, exact unless three
    particles share a point. A pair's overlap lens lies in both particles: it
    counts with its area when either lies wholly inside R, not at all when
    either misses R, and is clipped to R when both cross R's outline; lens
    geometries are built only for such pairs.

    Parameters
    ----------
    verts : (N, V, 2) world vertices, m
    nvp : (N,) vertex counts
    areas : (N,) particle areas, m^2
    overlaps : {"pairwise", "union", "ignore"}
    pairs : ((P,) int, (P,) int, (P,) float), optional
        The touching particle pairs and their overlap areas (m^2), e.g. a
        frame's particle-particle contacts and ``contact_overlap``; default:
        found with an STRtree and intersected with shapely.
    """

    def __init__(self, verts, nvp, areas, overlaps: str = "pairwise", pairs=None):
        self.overlaps = check_choice(overlaps, "overlaps", {"pairwise", "union", "ignore"})
        self.geoms = _shapely_particles(verts, nvp)
        self.areas = np.asarray(areas, dtype=np.float64)
        self.vmin = verts.min(axis=1)
        self.vmax = verts.max(axis=1)
        self._lens = {}
        if self.overlaps != "pairwise":
            return
        if pairs is None:
            if verts.shape[0]:
                left, right = shapely.STRtree(self.geoms).query(self.geoms, predicate="intersects")
                upper = left < right
                left, right = left[upper], right[upper]
            else:
                left = right = np.zeros(0, dtype=np.int64)
            lenses = shapely.intersection(self.geoms[left], self.geoms[right])
            self.pair_area = shapely.area(lenses)
            self._lens = dict(zip(range(left.size), lenses))
        else:
            left, right, area = (np.asarray(p) for p in pairs)
            left, right = left.astype(np.int64), right.astype(np.int64)
            if not (left.shape == right.shape == area.shape) or left.ndim != 1:
                raise MeasureError("pairs: expected three (P,) arrays (i, j, overlap area)")
            self.pair_area = np.asarray(area, dtype=np.float64)
        self.left, self.right = left, right

    @staticmethod
    def _near(lo, hi, bounds):
        x0, y0, x1, y1 = bounds
        return np.flatnonzero((hi[:, 0] >= x0) & (lo[:, 0] <= x1) & (hi[:, 1] >= y0) & (lo[:, 1] <= y1))

    def _lenses(self, idx):
        missing = [k for k in idx if k not in self._lens]
        if missing:
            m = np.asarray(missing)
            for k, g in zip(missing, shapely.intersection(self.geoms[self.left[m]], self.geoms[self.right[m]])):
                self._lens[k] = g
        return np.array([self._lens[k] for k in idx], dtype=object)

    def solid(self, region) -> float:
        """Solid area inside a shapely (Multi)Polygon ``region``, m^2."""
        if region.is_empty:
            return 0.0
        shapely.prepare(region)
        near = self._near(self.vmin, self.vmax, region.bounds)
        if near.size == 0:
            return 0.0
        g = self.geoms[near]
        touch = shapely.intersects(region, g)
        if self.overlaps == "union":
            return float(shapely.area(shapely.intersection(shapely.union_all(g[touch]), region)))
        inside = shapely.contains_properly(region, g)
        crossing = touch & ~inside
        total = float(self.areas[near[inside]].sum()) + \
            float(shapely.area(shapely.intersection(g[crossing], region)).sum())
        if self.overlaps == "pairwise" and self.left.size:
            # 0: outside R, 1: crossing its outline, 2: wholly inside
            status = np.zeros(self.areas.shape[0], dtype=np.int8)
            status[near[crossing]] = 1
            status[near[inside]] = 2
            sl, sr = status[self.left], status[self.right]
            # a lens lies in both particles: inside R if either is, outside if either is
            total -= float(self.pair_area[(sl > 0) & (sr > 0) & ((sl == 2) | (sr == 2))].sum())
            cut = np.flatnonzero((sl == 1) & (sr == 1) & (self.pair_area > 0))
            if cut.size:
                total -= float(shapely.area(shapely.intersection(self._lenses(cut), region)).sum())
        return total


def exact_solid_area(verts, nvp, areas, region, overlaps: str = "pairwise") -> float:
    """Solid area inside a shapely ``region``, m^2 (see :class:`ExactClipper`; build that
    once for several regions of the same frame).

    Parameters
    ----------
    verts : (N, V, 2) world vertices, m
    nvp : (N,) vertex counts
    areas : (N,) particle areas, m^2
    region : shapely Polygon or MultiPolygon
    overlaps : {"pairwise", "union", "ignore"}
    """
    check_choice(overlaps, "overlaps", {"pairwise", "union", "ignore"})
    near = np.flatnonzero(_select_near(verts, region.bounds))
    if near.size == 0:
        return 0.0
    return ExactClipper(verts[near], nvp[near], np.asarray(areas)[near], overlaps).solid(region)


def exact_void_ratio(positions, angles, shape_index, local_vertices, n_vertices, masks,
                     overlaps: str = "pairwise", shape_area=None) -> xr.Dataset:
    """Void ratio inside each mask polygon by exact polygon clipping (shapely).

    Parameters
    ----------
    positions, angles, shape_index, local_vertices, n_vertices, masks :
        as for :func:`raster_void_ratio`
    overlaps : {"pairwise", "union", "ignore"}
        Treatment of overlapping particles (module doc).
    shape_area : (S,) array, m^2, optional
        Tabulated shape areas (default: computed from the vertices).

    Returns
    -------
    xarray.Dataset as :func:`raster_void_ratio` (without pixel counts).
    """
    x = as_points(positions, "positions")
    a = as_vector(angles, "angles", x.shape[0])
    lv, nv, si = _check_shapes(local_vertices, n_vertices, shape_index, x.shape[0])
    polys = _polygon_list(masks, "masks")
    if shape_area is None:
        shape_area = np.array([abs(signed_area(lv[s, :nv[s]])) for s in range(lv.shape[0])])
    else:
        shape_area = as_vector(shape_area, "shape_area", lv.shape[0])
    verts, nvp = _particle_vertices((lv, nv, si), x, a)
    areas = shape_area[si]
    solid = np.zeros(len(polys))
    total = np.zeros(len(polys))
    for k, poly in enumerate(polys):
        region = shapely.Polygon(poly)
        if not region.is_valid:
            region = shapely.make_valid(region)
        solid[k] = exact_solid_area(verts, nvp, areas, region, overlaps)
        total[k] = region.area
    return _void_dataset(solid, total - solid, 1.0, "exact", overlaps=overlaps)


def void_partition(positions, angles, shape_index, local_vertices, n_vertices, band, specimen,
                   method: str = "raster", pixels_per_diameter: float = 40.0,
                   particle_diameter: float | None = None, overlaps: str = "pairwise") -> xr.Dataset:
    """The paper's eq. (4) quantities: global, band and remainder void ratios and alpha.

    Parameters
    ----------
    positions, angles, shape_index, local_vertices, n_vertices : the frame's particles
    band : (K, 2) array or list of them, m
        Band polygons (e.g. the masks of both arms of an X); their union is the band.
    specimen : (K, 2) array, m
        Specimen outline at this frame (the band is clipped to it).
    method : {"raster", "exact"}
    pixels_per_diameter, particle_diameter : raster options
    overlaps : exact option

    Returns
    -------
    xarray.Dataset with scalars ``e`` (global), ``e_s`` (band), ``e_r``
    (remainder), ``alpha`` = V_solid(band) / V_solid(specimen),
    ``alpha_volume`` = V(band) / V(specimen), ``identity_residual`` =
    ``e - (alpha e_s + (1 - alpha) e_r)``, and the areas.
    """
    x = as_points(positions, "positions")
    a = as_vector(angles, "angles", x.shape[0])
    lv, nv, si = _check_shapes(local_vertices, n_vertices, shape_index, x.shape[0])
    bands = _polygon_list(band, "band")
    spec = _polygon_list([specimen] if np.ndim(specimen) == 2 else specimen, "specimen")
    if len(spec) != 1:
        raise MeasureError("specimen: expected one polygon")
    spec = spec[0]
    check_choice(method, "method", {"raster", "exact"})
    verts, nvp = _particle_vertices((lv, nv, si), x, a)
    h = None
    if method == "raster":
        check_scalar(pixels_per_diameter, "pixels_per_diameter", 2.0, 2000.0)
        d = _mean_diameter(lv, nv, si) if particle_diameter is None else check_scalar(
            particle_diameter, "particle_diameter", 0.0, low_inclusive=False)
        h = d / pixels_per_diameter
    shape_area = np.array([abs(signed_area(lv[s, :nv[s]])) for s in range(lv.shape[0])])
    return partition_from_vertices(verts, nvp, shape_area[si], bands, spec, method, h, overlaps)


def partition_from_vertices(verts, nvp, areas, bands, spec, method, pixel_size=None,
                            overlaps="pairwise") -> xr.Dataset:
    """:func:`void_partition` on precomputed world vertices (no validation)."""
    if method == "raster":
        h = pixel_size
        b = (*spec.min(axis=0), *spec.max(axis=0))
        near = _select_near(verts, b)
        c = rasterize_counts(verts[near], nvp[near], [[spec], bands], h, b)
        # labels: bit0 solid, bit1 specimen, bit2 band; only pixels in the specimen count
        pa = h * h
        vs_B, vv_B = c[0b111] * pa, c[0b110] * pa
        vs_R, vv_R = c[0b011] * pa, c[0b010] * pa
        attrs = {"method": "raster", "pixel_size": h}
    else:
        S = shapely.Polygon(spec)
        if not S.is_valid:
            S = shapely.make_valid(S)
        B = shapely.intersection(shapely.union_all([shapely.make_valid(shapely.Polygon(p)) for p in bands]), S)
        vs_S = exact_solid_area(verts, nvp, areas, S, overlaps)
        vs_B = exact_solid_area(verts, nvp, areas, B, overlaps) if B.area > 0 else 0.0
        vv_B = B.area - vs_B
        vs_R = vs_S - vs_B
        vv_R = (S.area - B.area) - vs_R
        attrs = {"method": "exact", "overlaps": overlaps}
    vs, vv = vs_B + vs_R, vv_B + vv_R
    e = vv / vs
    e_s = vv_B / vs_B if vs_B > 0 else np.nan
    e_r = vv_R / vs_R if vs_R > 0 else np.nan
    alpha = vs_B / vs
    resid = e - (alpha * e_s + (1.0 - alpha) * e_r) if vs_B > 0 and vs_R > 0 else np.nan
    return xr.Dataset({
        "e": da(e, (), "1", "global void ratio of the specimen"),
        "e_s": da(e_s, (), "1", "void ratio of the band (union of masks)"),
        "e_r": da(e_r, (), "1", "void ratio of the remainder"),
        "alpha": da(alpha, (), "1", "band share of the solid volume (makes eq. 4 exact)"),
        "alpha_volume": da((vs_B + vv_B) / (vs + vv), (), "1", "band share of the total volume"),
        "identity_residual": da(resid, (), "1", "e - (alpha e_s + (1 - alpha) e_r)"),
        "band_area": da(vs_B + vv_B, (), "m^2", "band area"),
        "specimen_area": da(vs + vv, (), "m^2", "specimen area"),
        "band_solid_area": da(vs_B, (), "m^2", "solid area in the band"),
        "specimen_solid_area": da(vs, (), "m^2", "solid area in the specimen"),
    }, attrs=attrs)
