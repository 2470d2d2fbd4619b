"""Local measures inside masks, frame by frame: the per-frame engine of the run analysis.

Example
-------
>>> lm = LocalMeasures([a1, a2, b1, b2], bands=["A", "A", "B", "B"])
>>> res = lm.run(trajectory)           # xarray Dataset, dims (frame, mask), (frame, band), (frame,)
>>> res.gamma.sel(mask="A1").plot()

Regions. Every mask is measured on its own (dim ``mask``); masks sharing a
band label are measured together as that band (dim ``band``); all masks
together are the union, the "shear band" of the paper's eq. (4) (variables
with the suffix ``_s``, dim ``frame`` only). Every region is clipped to the
specimen outline (``specimen``), the same region ``global.nc``'s
``void_ratio`` uses, so band, remainder and global values stand on the same
footing (docs/local-measures.md, "One specimen region").
"""

from __future__ import annotations

import operator

import numpy as np
import shapely
import xarray as xr

from dembench.frame import Frame
from dembench.geometry import world_vertices
from dembench.io import iter_frames
from ._common import XY, MeasureError, check_choice, check_scalar
from .fabric import shape_long_axes
from .kinematics import _gradient_array, rate_measures, resolved_shear_rate
from .masks import Mask, points_in_polygon
from .triangles import _filter, _geometry_arrays, delaunay_triangles, sized_triangles
from .trajectory import Shapes, shapes_from_dataset
from .voids import ExactClipper, rasterize_counts

MAX_MASKS = 6      # one raster pass holds the outline and up to 6 masks (8-bit labels)


class _Triangulation:
    """Reference triangles kept from frame to frame while they stay well shaped.

    A Delaunay (or sized) set built on one configuration is reused on the next
    ones: the velocity gradient of any non-degenerate particle triple is valid
    (paper: triangles need not be the same at different times). The set is
    rebuilt once more than ``rebuild_fraction`` of it fails the quality filter
    (an inverted or slender triangle) at the current configuration.
    """

    def __init__(self, kind, min_angle, size, d_mean, rebuild_fraction):
        self.kind, self.min_angle, self.size, self.d = kind, min_angle, size, d_mean
        self.rebuild_fraction = rebuild_fraction
        self.tri = None
        self.n_builds = 0
        self.rejected = 0

    def _build(self, x):
        if self.kind == "delaunay":
            ts = delaunay_triangles(x, self.min_angle)
        else:
            ts = sized_triangles(x, self.size, self.d, min_angle=self.min_angle)
        self.n_builds += 1
        return ts.triangles

    def at(self, x):
        """(T, 3) counter-clockwise triangles usable at configuration x."""
        if isinstance(self.kind, np.ndarray):
            ts = _filter(x, self.kind, 0.0, None, {}, self.kind.shape[0], "fixed")
            self.rejected = ts.n_rejected
            return ts.triangles
        if self.tri is None:
            self.tri = self._build(x)
        area, _, amin, _ = _geometry_arrays(x, self.tri)
        good = (area > 0.0) & (amin >= self.min_angle)
        if good.mean() < 1.0 - self.rebuild_fraction:
            self.tri = self._build(x)
            area, _, amin, _ = _geometry_arrays(x, self.tri)
            good = (area > 0.0) & (amin >= self.min_angle)
        self.rejected = int((~good).sum())
        return self.tri[good]


class LocalMeasures:
    """Per-frame measures inside masks, their bands and their union.

    Parameters
    ----------
    masks : Mask or sequence of Mask, at most 6
        Names must be unique; they label the ``mask`` dimension.
    bands : sequence of str, optional
        Band label of each mask (e.g. ``["A", "A", "B", "B"]`` for the two arms
        of each band of an X); labels the ``band`` dimension. Default: no band
        dimension, each mask counts as its own band in the union's shear.
    triangles : {"delaunay", "sized"} or (T, 3) int array
        Reference triangles: built on the first configuration and reused while
        they stay well shaped (see ``rebuild_fraction``), or fixed triples.
    triangle_size : float
        Edge length in mean diameters for ``triangles="sized"``.
    min_angle : float, degree
        Quality filter of the triangles at every configuration.
    rebuild_fraction : float in (0, 1)
        The triangle set is rebuilt when more than this fraction of it fails
        the quality filter at the current configuration.
    velocities : {"stored", "finite_difference"}
        ``stored`` uses the frames' velocities and integrates rates with the
        trapezoidal rule. ``finite_difference`` takes each output interval's
        mean velocity ``(x_k - x_{k-1}) / dt`` on the interval's middle
        configuration; the accumulated strain is the sum over intervals of
        that rate times the interval, exact for a steady homogeneous flow
        whatever the output interval. Rates at frame k are then those of the
        interval ending at k (NaN at the first frame).
    void_method : {"raster", "exact", "both", None}
        ``raster`` (the paper's method, one pass over the outline's bounding
        box per frame), ``exact`` (polygon clipping), ``both`` (every frame).
    exact_every : int, >= 0
        With ``void_method="raster"``: also clip exactly at every
        ``exact_every``-th frame and at the last one, as a check (0: never).
    pixels_per_diameter : float
        Raster resolution (docs/local-measures.md tabulates its error).
    overlaps : {"pairwise", "union", "ignore"}
        Exact-clipping treatment of overlapping particles.
    band_direction : None, float or sequence of float (rad)
        Direction on which shear rates are resolved: None uses each mask's
        axis particles at every frame; a number fixes it (for all masks or per mask).
    specimen : "outline", (K, 2) array, Mask or None
        Specimen region: ``"outline"`` is the frame's stored outline (platens
        and membrane; :attr:`Frame.boundary`, an error when a frame has none),
        an array a fixed polygon, a Mask a particle-attached one, None no
        clipping and no eq. (4).
    fabric : bool
        Contact and particle-orientation fabric (the costly optional part).
    """

    def __init__(self, masks, bands=None, triangles="delaunay", triangle_size: float = 2.0,
                 min_angle: float = 15.0, rebuild_fraction: float = 0.05,
                 velocities: str = "stored", void_method="raster", exact_every: int = 0,
                 pixels_per_diameter: float = 32.0, overlaps: str = "pairwise",
                 band_direction=None, specimen="outline", fabric: bool = True):
        if isinstance(masks, Mask):
            masks = [masks]
        masks = list(masks)
        if not masks or not all(isinstance(m, Mask) for m in masks):
            raise MeasureError("masks: expected a Mask or a non-empty sequence of Mask objects")
        if len(masks) > MAX_MASKS:
            raise MeasureError(f"masks: at most {MAX_MASKS} masks, got {len(masks)}")
        names = [m.name for m in masks]
        if len(set(names)) != len(names):
            raise MeasureError(f"masks: names must be unique, got {names}")
        self.masks = masks
        if bands is None:
            self.bands = None
        else:
            self.bands = [str(b) for b in bands]
            if len(self.bands) != len(masks):
                raise MeasureError(f"bands: expected one label per mask ({len(masks)}), "
                                   f"got {len(self.bands)}")
        if isinstance(triangles, str):
            check_choice(triangles, "triangles", {"delaunay", "sized"})
        else:
            triangles = np.asarray(triangles, dtype=np.int64)
            if triangles.ndim != 2 or triangles.shape[1] != 3:
                raise MeasureError(f"triangles: expected 'delaunay', 'sized' or a (T, 3) array, "
                                   f"got {triangles.shape}")
        self.triangles = triangles
        self.triangle_size = check_scalar(triangle_size, "triangle_size", 0.0, low_inclusive=False)
        self.min_angle = check_scalar(min_angle, "min_angle", 0.0, 60.0, high_inclusive=False)
        self.rebuild_fraction = check_scalar(rebuild_fraction, "rebuild_fraction", 0.0, 1.0,
                                             low_inclusive=False, high_inclusive=False)
        self.velocities = check_choice(velocities, "velocities", {"stored", "finite_difference"})
        self.void_method = check_choice(void_method, "void_method", {"raster", "exact", "both", None})
        self.exact_every = check_scalar(exact_every, "exact_every", 0, integer=True)
        self.pixels_per_diameter = check_scalar(pixels_per_diameter, "pixels_per_diameter", 2.0, 2000.0)
        self.overlaps = check_choice(overlaps, "overlaps", {"pairwise", "union", "ignore"})
        if band_direction is None:
            self.band_direction = None
        else:
            bd = np.broadcast_to(np.asarray(band_direction, dtype=np.float64), (len(masks),)).copy()
            if not np.all(np.isfinite(bd)):
                raise MeasureError("band_direction: must be finite angles in rad")
            self.band_direction = bd
        if isinstance(specimen, str):
            if specimen != "outline":
                raise MeasureError(f"specimen: {specimen!r}; expected 'outline', a (K, 2) polygon, "
                                   f"a Mask or None (the convex hull is not the specimen: it adds "
                                   f"the outline's concave pockets to the void)")
        elif specimen is not None and not isinstance(specimen, Mask):
            specimen = np.asarray(specimen, dtype=np.float64)
            if specimen.ndim != 2 or specimen.shape[1] != 2 or specimen.shape[0] < 3:
                raise MeasureError(f"specimen: expected a polygon (K >= 3, 2), got {specimen.shape}")
        self.specimen = specimen
        self.fabric = bool(fabric)

    # ------------------------------------------------------------------ public

    def run(self, trajectory: xr.Dataset, frames=None, progress=None) -> xr.Dataset:
        """Measure every (or the listed) frame of a trajectory Dataset (docs/data-model.md).

        ``frames``: indices in 0 .. n_frames - 1 (None: all), measured in the given order.
        """
        if not isinstance(trajectory, xr.Dataset):
            raise MeasureError("trajectory: expected an xarray Dataset")
        shapes = shapes_from_dataset(trajectory)
        if self.velocities == "stored" and "velocity" not in trajectory.variables:
            raise MeasureError("velocities: 'stored' needs a 'velocity' variable; use 'finite_difference'")
        if isinstance(self.specimen, str) and "boundary_count" not in trajectory.variables:
            raise MeasureError("specimen: 'outline' needs the trajectory's 'boundary' (the specimen "
                               "outline); give a polygon, a Mask or None")
        total = trajectory.sizes["frame"]
        if frames is not None:
            try:
                frames = [operator.index(k) for k in frames]
            except TypeError:
                raise MeasureError(f"frames: expected integer frame indices, got "
                                   f"{list(frames)[:5]}") from None
            outside = [k for k in frames if not 0 <= k < total]
            if outside:
                raise MeasureError(f"frames: {outside[:5]} outside the trajectory's frames "
                                   f"0..{total - 1}")
        n = total if frames is None else len(frames)
        frames_it = iter_frames(trajectory, frames, velocities=self.velocities == "stored")
        return self.run_frames(shapes, frames_it, n_frames=n, progress=progress)

    def run_frames(self, shapes: Shapes, frames, n_frames: int | None = None, progress=None) -> xr.Dataset:
        """Measure a sequence of :class:`Frame` objects (consumed lazily).

        ``progress``: a callable receiving each frame index when it is done (e.g.
        a tqdm bar's ``update``), or None.
        """
        it = iter(frames)
        try:
            cur = next(it)
        except StopIteration:
            raise MeasureError("frames: at least one frame is needed") from None
        st = _State(self, shapes, cur, n_frames)
        prev, k = None, 0
        while cur is not None:
            nxt = next(it, None)
            st.measure(k, prev, cur, last=nxt is None)
            if progress is not None:
                progress(k)
            prev, cur = cur, nxt
            k += 1
        return st.assemble()


class _State:
    """Running state of one LocalMeasures pass: accumulators and per-frame records."""

    def __init__(self, lm: LocalMeasures, shapes: Shapes, first: Frame, n_frames):
        self.lm = lm
        self.shapes = shapes
        self.n = first.positions.shape[0]
        for m in lm.masks:
            m.check(first.positions)
        self.d = shapes.mean_diameter
        self.h = self.d / lm.pixels_per_diameter
        self.n_frames = n_frames
        self.areas = shapes.particle_area
        self.nvp = shapes.n_vertices[shapes.shape_index].astype(np.int64)
        axes = shape_long_axes(shapes.local_vertices, shapes.n_vertices)
        self.axis_angle = axes["axis_angle"].values[shapes.shape_index]
        self.elongated = axes["elongation"].values[shapes.shape_index] >= 1e-6
        self.tri = _Triangulation(lm.triangles, lm.min_angle, lm.triangle_size, self.d,
                                  lm.rebuild_fraction)
        m = len(lm.masks)
        labels = lm.bands if lm.bands is not None else [mk.name for mk in lm.masks]
        self.band_names = list(dict.fromkeys(labels))
        self.band_of = np.array([self.band_names.index(b) for b in labels])
        # regions: each mask, each band (its masks), the union
        self.regions = [[k] for k in range(m)]
        self.regions += [list(np.flatnonzero(self.band_of == b)) for b in range(len(self.band_names))]
        self.regions.append(list(range(m)))
        self.n_regions = len(self.regions)
        self.rotation = np.zeros(self.n)
        self.gamma = np.zeros(self.n_regions)
        self.gamma_inv = np.zeros(self.n_regions)
        self.prev_rate = None
        self.records = []

    # ------------------------------------------------------------------ per frame

    def _outline(self, fr: Frame):
        spec = self.lm.specimen
        if spec is None:
            return None
        if isinstance(spec, str):
            if fr.boundary is None:
                raise MeasureError("specimen: 'outline' needs every frame's boundary; this frame has none")
            return np.asarray(fr.boundary, dtype=np.float64)
        if isinstance(spec, Mask):
            return spec.vertices(fr.positions)
        return spec

    def _directions(self, x):
        lm = self.lm
        if lm.band_direction is not None:
            md = lm.band_direction.copy()
        else:
            md = np.array([mk.direction(x) for mk in lm.masks])
        out = np.empty(self.n_regions)
        for r, members in enumerate(self.regions):
            # the mean of axial directions: average the doubled angle
            a = md[members]
            out[r] = 0.5 * np.arctan2(np.sin(2 * a).mean(), np.cos(2 * a).mean())
        return out

    def _kinematics(self, x, v):
        """Area-weighted mean L per region, triangle counts and directions at configuration x."""
        tri = self.tri.at(x)
        L = _gradient_array(x, v, tri)
        area, cen, _, _ = _geometry_arrays(x, tri)
        ok = np.all(np.isfinite(L), axis=(1, 2))
        inside = np.stack([points_in_polygon(cen, mk.vertices(x)) for mk in self.lm.masks]) & ok
        Lr = np.full((self.n_regions, 2, 2), np.nan)
        weight = np.zeros(self.n_regions)
        n_tri = np.zeros(self.n_regions, dtype=np.int64)
        for r, members in enumerate(self.regions):
            sel = inside[members].any(axis=0)
            w = area[sel]
            n_tri[r] = int(sel.sum())
            weight[r] = w.sum()
            if weight[r] > 0:
                Lr[r] = np.einsum("t,tij->ij", w, L[sel]) / weight[r]
        return Lr, n_tri, weight, self._directions(x)

    @staticmethod
    def _rates(L, direction):
        D = 0.5 * (L + np.swapaxes(L, 1, 2))
        g = resolved_shear_rate(D, direction)
        _, gmax, _, _ = rate_measures(D)
        return g, gmax

    def measure(self, k, prev: Frame | None, cur: Frame, last: bool):
        lm = self.lm
        rec = {"time": cur.time}
        if prev is not None:
            dt = cur.time - prev.time
            if not dt > 0:
                raise MeasureError(f"frames: times must increase (frame {k})")
            dth = cur.angles - prev.angles
            self.rotation = self.rotation + (dth + np.pi) % (2 * np.pi) - np.pi
        if lm.velocities == "stored":
            if cur.velocities is None:
                raise MeasureError(f"velocities: frame {k} has no stored velocities")
            L, n_tri, wt, direction = self._kinematics(cur.positions, cur.velocities)
            g, gi = self._rates(L, direction)
            g, gi = np.nan_to_num(g), np.nan_to_num(gi)
            if prev is not None:
                inc, inc_i = 0.5 * (g + self.prev_rate[0]) * dt, 0.5 * (gi + self.prev_rate[1]) * dt
            else:
                inc, inc_i = np.zeros(self.n_regions), np.zeros(self.n_regions)
            self.prev_rate = (g, gi)
        elif prev is not None:
            mid = 0.5 * (prev.positions + cur.positions)
            L, n_tri, wt, direction = self._kinematics(mid, (cur.positions - prev.positions) / dt)
            g, gi = self._rates(L, direction)
            inc, inc_i = np.nan_to_num(g) * dt, np.nan_to_num(gi) * dt
        else:
            # no rate before the first interval; the direction is the mask's at this frame
            L = np.full((self.n_regions, 2, 2), np.nan)
            n_tri, wt = np.zeros(self.n_regions, dtype=np.int64), np.zeros(self.n_regions)
            direction = self._directions(cur.positions)
            g = gi = np.full(self.n_regions, np.nan)
            inc = inc_i = np.zeros(self.n_regions)
        self.gamma = self.gamma + inc
        self.gamma_inv = self.gamma_inv + inc_i
        rec.update(L=L, n_tri=n_tri, tri_weight=wt, direction=direction, shear_rate=g,
                   inv_rate=gi, gamma=self.gamma.copy(), gamma_inv=self.gamma_inv.copy(),
                   gamma_increment=inc, rejected=self.tri.rejected)
        rec.update(self._static(k, cur, last))
        self.records.append(rec)

    def _region_geometry(self, polys, outline):
        """Region areas within the outline, and a function giving each region's geometry.

        Masks wholly inside the outline are not clipped; when the masks are
        pairwise disjoint (the usual case) a band's or the union's area and
        solid area are the sums over its masks, so no union is built.
        """
        S = None
        if outline is not None:
            S = shapely.Polygon(outline)
            if not S.is_valid:
                S = shapely.make_valid(S)
            shapely.prepare(S)
        geoms = []
        for p in polys:
            g = shapely.Polygon(p)
            g = g if g.is_valid else shapely.make_valid(g)
            if S is not None and not S.contains_properly(g):
                g = shapely.intersection(g, S)
            geoms.append(g)
        m = len(geoms)
        disjoint = all(shapely.area(shapely.intersection(geoms[i], geoms[j])) == 0.0
                       for i in range(m) for j in range(i + 1, m)
                       if shapely.intersects(geoms[i], geoms[j]))
        mask_area = np.array([g.area for g in geoms])

        def region(r):
            members = self.regions[r]
            return geoms[members[0]] if len(members) == 1 else \
                shapely.union_all([geoms[j] for j in members])

        if disjoint:
            area = np.array([mask_area[members].sum() for members in self.regions])
        else:
            area = np.array([region(r).area for r in range(self.n_regions)])
        return S, geoms, disjoint, area, region

    def _static(self, k, fr: Frame, last: bool) -> dict:
        lm, sh = self.lm, self.shapes
        x = fr.positions
        nr = self.n_regions
        verts = world_vertices(sh.local_vertices, sh.n_vertices, sh.shape_index, x, fr.angles)
        polys = [mk.vertices(x) for mk in lm.masks]
        outline = self._outline(fr)
        S, geoms, disjoint, region_area, region = self._region_geometry(polys, outline)
        rec = {"region_area": region_area,
               "mask_valid": np.array([shapely.Polygon(p).is_valid for p in polys]),
               "polys": polys}
        spec = {}
        if lm.void_method in ("raster", "both"):
            solid, void, spec_counts = self._raster(verts, polys, outline)
            rec["void_raster"] = np.where(solid > 0, void / np.maximum(solid, 1), np.nan)
            if spec_counts is not None:
                spec["raster"] = spec_counts
        exact_now = lm.void_method in ("exact", "both") or (
            lm.exact_every > 0 and (k % lm.exact_every == 0 or last))
        if exact_now and lm.void_method is not None:
            clip = ExactClipper(verts, self.nvp, self.areas, lm.overlaps, pairs=fr.overlap_pairs())
            if disjoint:
                ms = np.array([clip.solid(g) for g in geoms])
                solid = np.array([ms[members].sum() for members in self.regions])
            else:
                solid = np.array([clip.solid(region(r)) for r in range(nr)])
            with np.errstate(divide="ignore", invalid="ignore"):
                rec["void_exact"] = np.where(solid > 0, (region_area - solid) / solid, np.nan)
            if S is not None:
                vs_S = clip.solid(S)
                spec["exact"] = (vs_S, S.area - vs_S, solid[-1], region_area[-1] - solid[-1])
        elif lm.void_method is not None:
            rec["void_exact"] = np.full(nr, np.nan)
        for method in ("raster", "exact"):
            if method in spec:
                rec["eq4_" + method] = _partition(*spec[method])
            elif S is not None and lm.void_method is not None:
                rec["eq4_" + method] = _partition(np.nan, np.nan, np.nan, np.nan)
        inside = np.stack([points_in_polygon(x, p) for p in polys])
        sel_r = [inside[members].any(axis=0) for members in self.regions]
        rec["n_particles"] = np.array([s.sum() for s in sel_r])
        rot = np.full((nr, 3), np.nan)
        for r, s in enumerate(sel_r):
            if s.any():
                v = self.rotation[s]
                rot[r] = (v.mean(), v.std(), np.abs(v).mean())
        rec["rotation"] = rot
        if lm.fabric:
            phi = fr.angles + self.axis_angle
            mm = np.stack([np.cos(phi), np.sin(phi)], axis=1)
            rec["orient"] = np.stack([_tensor_mean(mm, s & self.elongated) for s in sel_r])
        if fr.has_contacts:
            rec.update(self._contacts(fr, x, polys, sel_r, rec["region_area"]))
        return rec

    def _raster(self, verts, polys, outline):
        """Solid and void pixels per region within the outline, and the eq. (4) pixel counts."""
        groups = ([[outline]] if outline is not None else []) + [[p] for p in polys]
        pts = np.vstack([outline] + polys) if outline is not None else np.vstack(polys)
        b = (*pts.min(axis=0), *pts.max(axis=0))
        vmin, vmax = verts.min(axis=1), verts.max(axis=1)
        near = (vmax[:, 0] >= b[0]) & (vmin[:, 0] <= b[2]) & (vmax[:, 1] >= b[1]) & (vmin[:, 1] <= b[3])
        counts = rasterize_counts(verts[near], self.nvp[near], groups, self.h, b)
        labels = np.arange(counts.shape[0])
        solid_bit = (labels & 1) == 1
        first = 1
        if outline is not None:
            in_s = (labels & 2) == 2
            first = 2
        else:
            in_s = np.ones(labels.shape, dtype=bool)
        mask_bits = np.stack([(labels >> (first + j)) & 1 == 1 for j in range(len(polys))])
        solid = np.empty(self.n_regions)
        void = np.empty(self.n_regions)
        for r, members in enumerate(self.regions):
            in_r = mask_bits[members].any(axis=0) & in_s
            solid[r] = counts[in_r & solid_bit].sum()
            void[r] = counts[in_r & ~solid_bit].sum()
        if outline is None:
            return solid, void, None
        pa = self.h ** 2
        spec = (counts[in_s & solid_bit].sum() * pa, counts[in_s & ~solid_bit].sum() * pa,
                solid[-1] * pa, void[-1] * pa)
        return solid, void, spec

    def _contacts(self, fr, x, polys, sel_r, region_area):
        lm = self.lm
        nr = self.n_regions
        ci, cj = fr.contact_i, fr.contact_j
        wall = cj < 0
        pp = ~wall
        if fr.contact_point is not None:
            cp = fr.contact_point
        else:
            cp = 0.5 * (x[ci] + x[np.where(wall, ci, cj)])
        if fr.contact_normal is not None:
            normals = fr.contact_normal
        else:
            b = x[np.where(wall, ci, cj)] - x[ci]
            nb = np.hypot(b[:, 0], b[:, 1])
            normals = np.where(nb[:, None] > 0, b / np.where(nb > 0, nb, 1.0)[:, None], 0.0)
            pp &= nb > 0
        cin = np.stack([points_in_polygon(cp, p) for p in polys]) if cp.shape[0] else \
            np.zeros((len(polys), 0), dtype=bool)
        count = np.bincount(ci[pp], minlength=self.n) + np.bincount(cj[pp], minlength=self.n)
        coord = np.full((nr, 2), np.nan)
        cfab = np.full((nr, 2, 2), np.nan)
        stress = np.full((nr, 2, 2), np.nan)
        branch = x[np.where(pp, cj, ci)] - x[ci]
        for r, members in enumerate(self.regions):
            s = sel_r[r]
            if s.any():
                c = count[s]
                mech = c > 1
                coord[r] = (c.mean(), c[mech].mean() if mech.any() else np.nan)
            csel = cin[members].any(axis=0) & pp
            if lm.fabric:
                cfab[r] = _tensor_mean(normals, csel)
            if fr.contact_force is not None and region_area[r] > 0:
                stress[r] = np.einsum("ci,cj->ij", fr.contact_force[csel], branch[csel]) / region_area[r]
        out = dict(coord=coord, stress=stress,
                   normal_source="contact_normal" if fr.contact_normal is not None else "branch_vector")
        if lm.fabric:
            out["cfab"] = cfab
        return out

    # ------------------------------------------------------------------ output

    def assemble(self) -> xr.Dataset:
        lm, out = self.lm, self.records
        m, nb = len(lm.masks), len(self.band_names)
        idx_mask = slice(0, m)
        idx_band = slice(m, m + nb)

        def stack(key):
            return np.stack([r[key] for r in out])

        coords = {"frame": np.arange(len(out)), "mask": [mk.name for mk in lm.masks],
                  "i": XY, "j": XY, "xy": XY}
        with_bands = lm.bands is not None
        if with_bands:
            coords["band"] = self.band_names
            coords["mask_band"] = ("mask", [self.band_names[b] for b in self.band_of])
        # variables are collected and the Dataset is built once (assigning one by one
        # re-aligns every coordinate each time, which cost more than the measures)
        ds = {}
        ds["time"] = da(stack("time"), ("frame",), "s", "time")

        def put(name, values, units, long_name, tensor=False, **attrs):
            """values (frame, region, ...) -> mask, band and union variables."""
            mk = tensor_da if tensor else da
            ds[name] = mk(values[:, idx_mask], ("frame", "mask"), units, long_name + " (mask)", **attrs)
            if with_bands:
                ds["band_" + name] = mk(values[:, idx_band], ("frame", "band"), units,
                                        long_name + " (band: union of its masks)", **attrs)
            ds[name + "_s"] = mk(values[:, -1], ("frame",), units,
                                 long_name + " (union of all masks: the shear band of eq. 4)", **attrs)

        L = stack("L")
        D = 0.5 * (L + np.swapaxes(L, -1, -2))
        W = 0.5 * (L - np.swapaxes(L, -1, -2))
        vol, gmax, theta, spin = rate_measures(D, W)
        fm = ("frame", "mask")
        ds["L"] = tensor_da(L[:, idx_mask], fm, "1/s", "area-weighted mean velocity gradient in the mask")
        ds["D"] = tensor_da(D[:, idx_mask], fm, "1/s", "mean rate of deformation in the mask")
        ds["W"] = tensor_da(W[:, idx_mask], fm, "1/s", "mean spin tensor in the mask")
        ds["spin"] = da(spin[:, idx_mask], fm, "rad/s", "mean spin W_yx")
        ds["volumetric_rate"] = da(vol[:, idx_mask], fm, "1/s", "tr D (areal rate, expansion positive)")
        ds["max_shear_rate"] = da(gmax[:, idx_mask], fm, "1/s", "shear invariant d1 - d2 of the mean D")
        ds["principal_angle"] = da(theta[:, idx_mask], fm, "rad", "major principal direction of the mean D")
        direction = stack("direction")
        ds["band_direction"] = da(direction[:, idx_mask], fm, "rad",
                                  "direction t on which D is resolved (the mask's axis)")
        rate = stack("shear_rate")
        ds["shear_rate"] = da(rate[:, idx_mask], fm, "1/s",
                              "engineering shear rate 2 t.D.n resolved on the band direction")
        gamma = stack("gamma")
        sign_note = ("t = (cos a, sin a) along the band, a in (-90, 90] deg, n = t turned by "
                     "+90 deg; under axial compression a band rising to the right shears with "
                     "gamma < 0, a falling one with gamma > 0")
        ds["gamma"] = da(gamma[:, idx_mask], fm, "1",
                         "accumulated local shear strain, time integral of 2 t.D.n", sign_convention=sign_note)
        ds["accumulated_shear_invariant"] = da(stack("gamma_inv")[:, idx_mask], fm, "1",
                                               "time integral of the shear invariant d1 - d2")
        if with_bands:
            ds["band_gamma"] = da(gamma[:, idx_band], ("frame", "band"), "1",
                                  "accumulated local shear strain of the band (mean D over its "
                                  "masks resolved on their mean direction)", sign_convention=sign_note)
        # union: each band's increments taken in its own sense of slip, area-weighted
        inc = stack("gamma_increment")[:, idx_band]
        wt = stack("tri_weight")[:, idx_band]
        sense = np.where(gamma[-1, idx_band] < 0, -1.0, 1.0)
        share = np.where(wt.sum(axis=1, keepdims=True) > 0, wt / np.maximum(wt.sum(axis=1, keepdims=True), 1e-300), 0.0)
        ds["gamma_s"] = da(np.cumsum((share * sense * inc).sum(axis=1)), ("frame",), "1",
                           "accumulated local shear strain of the union of the bands: per interval "
                           "the triangle-area-weighted mean over the bands of each band's increment "
                           "in its own sense of slip (sign of its final strain); positive")
        ds["n_triangles"] = da(stack("n_tri")[:, idx_mask], fm, "1", "reference triangles in the mask")
        ds["triangles_rejected"] = da(stack("rejected"), ("frame",), "1",
                                      "triangles failing the quality filter at the frame")
        put("n_particles", stack("n_particles"), "1", "particles with centroid in the region")
        put("area", stack("region_area"), "m^2", "area of the region within the specimen outline")
        ds["mask_valid"] = da(stack("mask_valid").astype(np.int8), fm, "1", "mask polygon is simple")
        polys = [r["polys"] for r in out]
        kmax = max(len(mk.particle_ids) for mk in lm.masks)
        mv = np.full((len(out), m, kmax, 2), np.nan)
        for f, ps in enumerate(polys):
            for j, p in enumerate(ps):
                mv[f, j, :p.shape[0]] = p
        ds["mask_vertices"] = da(mv, ("frame", "mask", "mask_vertex", "xy"), "m",
                                 "mask polygon (vertex particles' centroids), NaN padded")
        if "void_raster" in out[0]:
            put("void_ratio", stack("void_raster"), "1", "void ratio (raster)",
                pixels_per_diameter=lm.pixels_per_diameter, method="raster")
        if "void_exact" in out[0]:
            name = "void_ratio" if "void_raster" not in out[0] else "void_ratio_exact"
            put(name, stack("void_exact"), "1", "void ratio (exact clipping; NaN where not computed)",
                method="exact", overlaps=lm.overlaps)
        for method in ("raster", "exact"):
            if "eq4_" + method not in out[0]:
                continue
            sfx = "" if (method == "raster" or "eq4_raster" not in out[0]) else "_exact"
            p = np.array([r["eq4_" + method] for r in out])
            ds["e" + sfx] = da(p[:, 0], ("frame",), "1",
                               f"specimen void ratio within the outline ({method}); same region as "
                               f"global.nc void_ratio")
            ds["e_r" + sfx] = da(p[:, 1], ("frame",), "1", f"remainder void ratio ({method})")
            ds["alpha" + sfx] = da(p[:, 2], ("frame",), "1",
                                   f"band share of the solid area, makes eq. (4) exact ({method})")
            ds["alpha_volume" + sfx] = da(p[:, 3], ("frame",), "1",
                                          f"band share of the specimen area ({method})")
            ds["identity_residual" + sfx] = da(p[:, 4], ("frame",), "1",
                                               "e - (alpha e_s + (1 - alpha) e_r)")
            if sfx == "":
                ds["alpha_reference"] = da(p[0, 3], (), "1",
                                           "band share of the specimen area at the first frame "
                                           "(the paper's alpha)")
        rot = stack("rotation")
        for j, nm in enumerate(("mean", "std", "mean_abs")):
            put(f"rotation_{nm}", rot[..., j], "rad", f"{nm} of particle rotation since the first frame")
        if lm.fabric:
            of = stack("orient")
            put("orientation_fabric", of, "1", "particle-orientation fabric <m m> of long axes", tensor=True)
            a, ang = _anisotropy(of)
            put("orientation_anisotropy", a, "1", "orientation fabric anisotropy 2 (f1 - f2)")
            put("orientation_direction", ang, "rad", "major direction of the orientation fabric")
        if all("coord" in r for r in out):
            c = stack("coord")
            put("coordination", c[..., 0], "1", "particle-particle contacts per particle")
            put("mechanical_coordination", c[..., 1], "1", "contacts per particle, rattlers (<= 1) excluded")
            st = stack("stress")
            put("stress", st, "Pa", "Love-Weber stress of the contacts in the region (compression +)",
                tensor=True)
            sym = 0.5 * (st + np.swapaxes(st, -1, -2))
            p_ = 0.5 * (sym[..., 0, 0] + sym[..., 1, 1])
            q_ = 0.5 * np.sqrt((sym[..., 0, 0] - sym[..., 1, 1]) ** 2 + 4 * sym[..., 0, 1] ** 2)
            put("mean_stress", p_, "Pa", "mean stress (s1 + s2) / 2")
            with np.errstate(divide="ignore", invalid="ignore"):
                put("stress_ratio", np.where(p_ - q_ > 0, (p_ + q_) / (p_ - q_), np.nan), "1",
                    "principal stress ratio s1 / s2")
            if lm.fabric:
                cf = stack("cfab")
                put("contact_fabric", cf, "1", "contact-normal fabric <n n>", tensor=True,
                    normal_source=out[0]["normal_source"])
                a, ang = _anisotropy(cf)
                put("contact_anisotropy", a, "1", "contact fabric anisotropy 2 (f1 - f2)")
                put("contact_direction", ang, "rad", "major direction of the contact fabric")
        for sfx in ("", "_exact"):
            if f"void_ratio{sfx}_s" in ds and f"e{sfx}" in ds:
                v = ds[f"void_ratio{sfx}_s"]
                ds[f"e_s{sfx}"] = da(v.values, v.dims, "1", "band void ratio (union of the masks), "
                                     "eq. (4)'s e_s", **{k: a for k, a in v.attrs.items()
                                                         if k not in ("units", "long_name")})
        ds = xr.Dataset(ds, coords=coords)
        ds.attrs.update(velocities=lm.velocities, mean_diameter=self.d,
                        triangles=lm.triangles if isinstance(lm.triangles, str) else "fixed",
                        triangulations_built=self.tri.n_builds,
                        void_method=str(lm.void_method), exact_every=lm.exact_every,
                        pixels_per_diameter=lm.pixels_per_diameter, fabric=int(lm.fabric),
                        specimen=("outline" if isinstance(lm.specimen, str) else
                                  "none" if lm.specimen is None else
                                  "mask" if isinstance(lm.specimen, Mask) else "polygon"))
        return ds


def da(values, dims, units, long_name, **attrs) -> xr.Variable:
    """A variable with CF ``units`` and ``long_name`` (coordinates are set once, on the Dataset)."""
    return xr.Variable(dims, np.asarray(values), {"units": units, "long_name": long_name, **attrs})


def tensor_da(values, lead_dims, units, long_name, **attrs) -> xr.Variable:
    return da(values, tuple(lead_dims) + ("i", "j"), units, long_name, **attrs)


def _partition(vs_S, vv_S, vs_B, vv_B):
    """(e, e_r, alpha, alpha_volume, identity residual) from solid / void areas of S and B."""
    vs_R, vv_R = vs_S - vs_B, vv_S - vv_B
    with np.errstate(divide="ignore", invalid="ignore"):
        e = vv_S / vs_S
        e_s = vv_B / vs_B if vs_B > 0 else np.nan
        e_r = vv_R / vs_R if vs_R > 0 else np.nan
        alpha = vs_B / vs_S
        alpha_v = (vs_B + vv_B) / (vs_S + vv_S)
    resid = e - (alpha * e_s + (1.0 - alpha) * e_r)
    return np.array([e, e_r, alpha, alpha_v, resid])


def _tensor_mean(v, sel):
    """<v (x) v> over the selected unit vectors, (2, 2); NaN for an empty selection."""
    if not sel.any():
        return np.full((2, 2), np.nan)
    s = v[sel]
    return s.T @ s / s.shape[0]


def _anisotropy(F):
    """Anisotropy 2 (f1 - f2) and major direction (rad) of (..., 2, 2) fabric tensors."""
    fxx, fyy, fxy = F[..., 0, 0], F[..., 1, 1], 0.5 * (F[..., 0, 1] + F[..., 1, 0])
    tr = fxx + fyy
    with np.errstate(divide="ignore", invalid="ignore"):
        a = 2.0 * np.sqrt((fxx - fyy) ** 2 + 4.0 * fxy ** 2) / tr
    return a, 0.5 * np.arctan2(2.0 * fxy, fxx - fyy)
