"""Local measures inside masks, frame by frame: the analysis object of issue 4.

Example
-------
>>> lm = LocalMeasures([mask_a, mask_b], void_method="raster", pixels_per_diameter=36)
>>> res = lm.run(trajectory)                     # xarray Dataset, dims (frame, mask, ...)
>>> res.accumulated_shear_strain.sel(mask="band0").plot()
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
import xarray as xr
from scipy.spatial import ConvexHull

from dembench.geometry import world_vertices
from ._common import MeasureError, check_choice, check_scalar, da, tensor_da
from .fabric import contact_fabric, coordination_number, love_weber_stress, orientation_fabric
from .kinematics import _gradient_array, rate_measures, resolved_shear_rate
from .masks import Mask, points_in_polygon
from .triangles import _filter, _geometry_arrays, delaunay_triangles, sized_triangles
from .trajectory import Frame, Shapes, iter_frames, shapes_from_dataset
from .voids import _select_near, exact_solid_area, partition_from_vertices, rasterize_counts


@dataclass
class _Kin:
    """Per-mask kinematics of one state: mean L (area-weighted) and triangle count."""

    L: np.ndarray          # (M, 2, 2)
    n_tri: np.ndarray      # (M,)
    direction: np.ndarray  # (M,)
    rejected: int


class LocalMeasures:
    """Per-frame measures inside one or several masks.

    Parameters
    ----------
    masks : Mask or sequence of Mask
        Names must be unique; they label the ``mask`` dimension.
    triangles : {"delaunay", "sized"} or (T, 3) int array
        Reference triangles, rebuilt at every frame (``delaunay``/``sized``)
        or fixed particle triples.
    triangle_size : float
        Edge length in mean diameters for ``triangles="sized"``.
    min_angle : float, degree
        Quality filter of rebuilt triangles.
    velocities : {"stored", "finite_difference"}
        ``stored`` uses the frames' velocities and integrates rates with the
        trapezoidal rule. ``finite_difference`` takes velocities from positions:
        rates at frame k from central differences, and the accumulated strain
        as a sum over intervals of the rate of the interval (velocity
        dx/dt at the interval's mid-configuration), which is exact for a
        steady homogeneous flow whatever the output interval.
    void_method : {"raster", "exact", "both", None}
    pixels_per_diameter : float
        Raster resolution.
    overlaps : {"pairwise", "union", "ignore"}
        Exact-clipping treatment of overlapping particles.
    band_direction : None, float or sequence of float (rad)
        Direction on which the shear rate is resolved: None uses each mask's
        axis particles at every frame; a number fixes it (for all masks or per mask).
    specimen : "hull", Mask or None
        Specimen outline for the eq. (4) partition (``e``, ``e_s``, ``e_r``,
        ``alpha``); "hull" is the convex hull of all particle vertices at the
        frame; None skips it. The band is the union of the masks.
    """

    def __init__(self, masks, triangles="delaunay", triangle_size: float = 2.0, min_angle: float = 15.0,
                 velocities: str = "stored", void_method="raster", pixels_per_diameter: float = 40.0,
                 overlaps: str = "pairwise", band_direction=None, specimen="hull"):
        if isinstance(masks, Mask):
            masks = [masks]
        masks = list(masks)
        if not masks or not all(isinstance(m, Mask) for m in masks):
            raise MeasureError("masks: expected a Mask or a non-empty sequence of Mask objects")
        names = [m.name for m in masks]
        if len(set(names)) != len(names):
            raise MeasureError(f"masks: names must be unique, got {names}")
        self.masks = masks
        if isinstance(triangles, str):
            check_choice(triangles, "triangles", {"delaunay", "sized"})
        else:
            triangles = np.asarray(triangles, dtype=np.int64)
            if triangles.ndim != 2 or triangles.shape[1] != 3:
                raise MeasureError(f"triangles: expected 'delaunay', 'sized' or a (T, 3) array, got {triangles.shape}")
        self.triangles = triangles
        self.triangle_size = check_scalar(triangle_size, "triangle_size", 0.0, low_inclusive=False)
        self.min_angle = check_scalar(min_angle, "min_angle", 0.0, 60.0, high_inclusive=False)
        self.velocities = check_choice(velocities, "velocities", {"stored", "finite_difference"})
        self.void_method = check_choice(void_method, "void_method", {"raster", "exact", "both", None})
        self.pixels_per_diameter = check_scalar(pixels_per_diameter, "pixels_per_diameter", 2.0, 2000.0)
        self.overlaps = check_choice(overlaps, "overlaps", {"pairwise", "union", "ignore"})
        if band_direction is None:
            self.band_direction = None
        else:
            bd = np.broadcast_to(np.asarray(band_direction, dtype=np.float64), (len(masks),)).copy()
            if not np.all(np.isfinite(bd)):
                raise MeasureError("band_direction: must be finite angles in rad")
            self.band_direction = bd
        if not (specimen is None or specimen == "hull" or isinstance(specimen, Mask)):
            raise MeasureError("specimen: expected 'hull', a Mask or None")
        self.specimen = specimen

    # ------------------------------------------------------------------ public

    def run(self, trajectory: xr.Dataset, frames=None) -> xr.Dataset:
        """Measure every (or the listed) frame of a trajectory Dataset (docs/data-model.md)."""
        if not isinstance(trajectory, xr.Dataset):
            raise MeasureError("trajectory: expected an xarray Dataset")
        shapes = shapes_from_dataset(trajectory)
        if self.velocities == "stored" and "velocity" not in trajectory.variables:
            raise MeasureError("velocities: 'stored' needs a 'velocity' variable; use 'finite_difference'")
        res = self.run_frames(shapes, iter_frames(trajectory, frames))
        return res

    def run_frames(self, shapes: Shapes, frames) -> xr.Dataset:
        """Measure a sequence of :class:`Frame` objects (consumed lazily, one ahead)."""
        it = iter(frames)
        try:
            cur = next(it)
        except StopIteration:
            raise MeasureError("frames: at least one frame is needed") from None
        nxt = next(it, None)
        prev = None
        d_mean = shapes.mean_diameter
        out = []
        gamma = np.zeros(len(self.masks))
        gamma_inv = np.zeros(len(self.masks))
        rotation = np.zeros(cur.positions.shape[0])
        prev_rate = None
        k = 0
        while cur is not None:
            if self.velocities == "stored":
                if cur.velocities is None:
                    raise MeasureError(f"velocities: frame {k} has no stored velocities")
                vel = cur.velocities
            else:
                if prev is None and nxt is None:
                    raise MeasureError("velocities: 'finite_difference' needs at least 2 frames")
                a = prev if prev is not None else cur
                b = nxt if nxt is not None else cur
                vel = (b.positions - a.positions) / (b.time - a.time)
            kin = self._kinematics(cur.positions, vel, d_mean)
            g_now, inv_now = self._rates(kin)
            if prev is not None:
                dt = cur.time - prev.time
                if dt <= 0:
                    raise MeasureError(f"frames: times must increase (frame {k})")
                if self.velocities == "stored":
                    gamma += 0.5 * (g_now + prev_rate[0]) * dt
                    gamma_inv += 0.5 * (inv_now + prev_rate[1]) * dt
                else:
                    mid = 0.5 * (prev.positions + cur.positions)
                    kin_mid = self._kinematics(mid, (cur.positions - prev.positions) / dt, d_mean)
                    g_mid, inv_mid = self._rates(kin_mid)
                    gamma += g_mid * dt
                    gamma_inv += inv_mid * dt
                dth = cur.angles - prev.angles
                rotation = rotation + (dth + np.pi) % (2 * np.pi) - np.pi
            prev_rate = (g_now, inv_now)
            rec = self._static(shapes, cur, rotation, d_mean)
            rec.update(time=cur.time, L=kin.L, n_tri=kin.n_tri, direction=kin.direction,
                       rejected=kin.rejected, shear_rate=g_now, inv_rate=inv_now,
                       gamma=gamma.copy(), gamma_inv=gamma_inv.copy())
            out.append(rec)
            prev, cur = cur, nxt
            nxt = next(it, None) if cur is not None else None
            k += 1
        return self._assemble(out, d_mean)

    # ------------------------------------------------------------------ parts

    def _triangle_set(self, x, d_mean):
        if isinstance(self.triangles, np.ndarray):
            return _filter(x, self.triangles, 0.0, None, {}, self.triangles.shape[0], "fixed")
        if self.triangles == "delaunay":
            return delaunay_triangles(x, self.min_angle)
        return sized_triangles(x, self.triangle_size, d_mean, min_angle=self.min_angle)

    def _kinematics(self, x, v, d_mean) -> _Kin:
        ts = self._triangle_set(x, d_mean)
        tri = ts.triangles
        L = _gradient_array(x, v, tri)
        area, cen, _, _ = _geometry_arrays(x, tri)
        m = len(self.masks)
        Lm = np.full((m, 2, 2), np.nan)
        n_tri = np.zeros(m, dtype=np.int64)
        direction = np.zeros(m)
        ok = np.all(np.isfinite(L), axis=(1, 2))
        for k, mask in enumerate(self.masks):
            poly = mask.vertices(x)
            inside = points_in_polygon(cen, poly) & ok
            w = np.abs(area[inside])
            n_tri[k] = int(inside.sum())
            if w.sum() > 0:
                Lm[k] = np.einsum("t,tij->ij", w, L[inside]) / w.sum()
            direction[k] = mask.direction(x) if self.band_direction is None else self.band_direction[k]
        return _Kin(Lm, n_tri, direction, ts.n_rejected)

    @staticmethod
    def _rates(kin: _Kin):
        D = 0.5 * (kin.L + np.swapaxes(kin.L, 1, 2))
        g = resolved_shear_rate(D, kin.direction)
        _, gmax, _, _ = rate_measures(D)
        # a mask holding no triangle contributes no strain rather than NaN forever
        return np.nan_to_num(g), np.nan_to_num(gmax)

    def _static(self, shapes: Shapes, fr: Frame, rotation, d_mean) -> dict:
        x = fr.positions
        m = len(self.masks)
        verts = world_vertices(shapes.local_vertices, shapes.n_vertices, shapes.shape_index, x, fr.angles)
        nvp = shapes.n_vertices[shapes.shape_index].astype(np.int64)
        areas = shapes.particle_area
        polys = [mk.vertices(x) for mk in self.masks]
        rec = {"mask_area": np.array([abs(_shoelace(p)) for p in polys]),
               "mask_valid": np.array([shapely.Polygon(p).is_valid for p in polys])}
        h = d_mean / self.pixels_per_diameter
        if self.void_method in ("raster", "both"):
            e = np.full(m, np.nan)
            for k, poly in enumerate(polys):
                b = (*poly.min(axis=0), *poly.max(axis=0))
                near = _select_near(verts, b)
                c = rasterize_counts(verts[near], nvp[near], [[poly]], h, b)
                e[k] = c[2] / c[3] if c[3] else np.nan
            rec["void_raster"] = e
        if self.void_method in ("exact", "both"):
            e = np.full(m, np.nan)
            for k, poly in enumerate(polys):
                region = shapely.Polygon(poly)
                if not region.is_valid:
                    region = shapely.make_valid(region)
                solid = exact_solid_area(verts, nvp, areas, region, self.overlaps)
                e[k] = (region.area - solid) / solid if solid > 0 else np.nan
            rec["void_exact"] = e
        if self.specimen is not None and self.void_method is not None:
            if self.specimen == "hull":
                pts = verts.reshape(-1, 2)
                spec = pts[ConvexHull(pts).vertices]
            else:
                spec = self.specimen.vertices(x)
            method = "exact" if self.void_method == "exact" else "raster"
            part = partition_from_vertices(verts, nvp, areas, polys, spec, method, h, self.overlaps)
            for name in ("e", "e_s", "e_r", "alpha", "alpha_volume", "identity_residual"):
                rec["eq4_" + name] = float(part[name].values)
        inside_p = [points_in_polygon(x, p) for p in polys]
        rec["n_particles"] = np.array([s.sum() for s in inside_p])
        rot = np.full((m, 3), np.nan)
        orient = np.full((m, 2, 2), np.nan)
        orient_a = np.full((m, 2), np.nan)
        for k, sel in enumerate(inside_p):
            if sel.any():
                r = rotation[sel]
                rot[k] = (r.mean(), r.std(), np.abs(r).mean())
            of = orientation_fabric(fr.angles, shapes.shape_index, shapes.local_vertices,
                                    shapes.n_vertices, sel)
            orient[k] = of["tensor"].values
            orient_a[k] = (float(of["anisotropy"]), float(of["anisotropy_direction"]))
        rec.update(rotation=rot, orient=orient, orient_a=orient_a)
        if fr.has_contacts:
            ci, cj = fr.contact_i, fr.contact_j
            wall = cj < 0
            if fr.contact_point is not None:
                cp = fr.contact_point
                usable = np.ones(ci.shape[0], dtype=bool)
            else:
                cp = 0.5 * (x[ci] + x[np.where(wall, ci, cj)])
                usable = ~wall
            if fr.contact_normal is not None:
                normals = fr.contact_normal
            else:
                b = x[np.where(wall, ci, cj)] - x[ci]
                nb = np.hypot(b[:, 0], b[:, 1])
                normals = np.where(nb[:, None] > 0, b / np.where(nb > 0, nb, 1.0)[:, None], 0.0)
                usable = usable & ~wall & (nb > 0)
            coord = np.full((m, 2), np.nan)
            cfab = np.full((m, 2, 2), np.nan)
            cfab_a = np.full((m, 2), np.nan)
            stress = np.full((m, 2, 2), np.nan)
            for k, poly in enumerate(polys):
                cz = coordination_number(ci, cj, inside_p[k])
                coord[k] = (float(cz["coordination"]), float(cz["mechanical_coordination"]))
                csel = points_in_polygon(cp, poly) & usable
                cf = contact_fabric(normals, csel)
                cfab[k] = cf["tensor"].values
                cfab_a[k] = (float(cf["anisotropy"]), float(cf["anisotropy_direction"]))
                if fr.contact_force is not None and rec["mask_area"][k] > 0:
                    st = love_weber_stress(ci, cj, fr.contact_force, x, rec["mask_area"][k], csel)
                    stress[k] = st["stress"].values
            rec.update(coord=coord, cfab=cfab, cfab_a=cfab_a, stress=stress,
                       normal_source="contact_normal" if fr.contact_normal is not None else "branch_vector")
        return rec

    def _assemble(self, out, d_mean) -> xr.Dataset:
        names = [m.name for m in self.masks]
        coords = {"frame": np.arange(len(out)), "mask": names}

        def stack(key):
            return np.stack([r[key] for r in out])

        fm = ("frame", "mask")
        ds = xr.Dataset(coords=coords)
        ds["time"] = da(stack("time"), ("frame",), "s", "time")
        L = stack("L")
        D = 0.5 * (L + np.swapaxes(L, -1, -2))
        W = 0.5 * (L - np.swapaxes(L, -1, -2))
        vol, gmax, theta, spin = rate_measures(D, W)
        ds["L"] = tensor_da(L, fm, "1/s", "area-weighted mean velocity gradient in the mask")
        ds["D"] = tensor_da(D, fm, "1/s", "mean rate of deformation in the mask")
        ds["W"] = tensor_da(W, fm, "1/s", "mean spin tensor in the mask")
        ds["spin"] = da(spin, fm, "rad/s", "mean spin W_yx")
        ds["volumetric_rate"] = da(vol, fm, "1/s", "tr D (areal rate, expansion positive)")
        ds["max_shear_rate"] = da(gmax, fm, "1/s", "shear invariant d1 - d2 of the mean D")
        ds["principal_angle"] = da(theta, fm, "rad", "major principal direction of the mean D")
        ds["band_direction"] = da(stack("direction"), fm, "rad", "band direction used to resolve D")
        ds["shear_rate"] = da(stack("shear_rate"), fm, "1/s",
                              "engineering shear rate 2 t.D.n resolved on the band direction")
        ds["accumulated_shear_strain"] = da(stack("gamma"), fm, "1",
                                            "accumulated local shear strain, time integral of 2 t.D.n")
        ds["accumulated_shear_invariant"] = da(stack("gamma_inv"), fm, "1",
                                               "time integral of the shear invariant d1 - d2")
        ds["n_triangles"] = da(stack("n_tri"), fm, "1", "reference triangles in the mask")
        ds["triangles_rejected"] = da(stack("rejected"), ("frame",), "1", "triangles rejected by the filter")
        ds["mask_area"] = da(stack("mask_area"), fm, "m^2", "mask area")
        ds["mask_valid"] = da(stack("mask_valid"), fm, "1", "mask polygon is simple")
        ds["n_particles"] = da(stack("n_particles"), fm, "1", "particles with centroid in the mask")
        if "void_raster" in out[0]:
            ds["void_ratio_raster"] = da(stack("void_raster"), fm, "1", "local void ratio (raster)",
                                         pixels_per_diameter=self.pixels_per_diameter)
        if "void_exact" in out[0]:
            ds["void_ratio_exact"] = da(stack("void_exact"), fm, "1", "local void ratio (exact clipping)",
                                        overlaps=self.overlaps)
        if "void_raster" in out[0] or "void_exact" in out[0]:
            ds["void_ratio"] = ds["void_ratio_raster" if "void_raster" in out[0] else "void_ratio_exact"]
        if "eq4_e" in out[0]:
            ds["e"] = da(stack("eq4_e"), ("frame",), "1", "global void ratio")
            ds["e_s"] = da(stack("eq4_e_s"), ("frame",), "1", "band void ratio (union of masks)")
            ds["e_r"] = da(stack("eq4_e_r"), ("frame",), "1", "remainder void ratio")
            ds["alpha"] = da(stack("eq4_alpha"), ("frame",), "1", "band share of the solid volume")
            ds["alpha_volume"] = da(stack("eq4_alpha_volume"), ("frame",), "1", "band share of the total volume")
            ds["alpha_reference"] = da(out[0]["eq4_alpha_volume"], (), "1",
                                       "band share of the total volume at the first frame (paper's alpha)")
            ds["identity_residual"] = da(stack("eq4_identity_residual"), ("frame",), "1",
                                         "e - (alpha e_s + (1 - alpha) e_r)")
        rot = stack("rotation")
        for j, nm in enumerate(("mean", "std", "mean_abs")):
            ds[f"rotation_{nm}"] = da(rot[..., j], fm, "rad", f"{nm} of particle rotation since the first frame")
        ds["orientation_fabric"] = tensor_da(stack("orient"), fm, "1", "particle-orientation fabric <m m>")
        oa = stack("orient_a")
        ds["orientation_anisotropy"] = da(oa[..., 0], fm, "1", "orientation fabric anisotropy")
        ds["orientation_direction"] = da(oa[..., 1], fm, "rad", "orientation fabric major direction")
        if all("coord" in r for r in out):
            c = stack("coord")
            ds["coordination"] = da(c[..., 0], fm, "1", "coordination number")
            ds["mechanical_coordination"] = da(c[..., 1], fm, "1", "coordination number without rattlers")
            ds["contact_fabric"] = tensor_da(stack("cfab"), fm, "1", "contact-normal fabric <n n>",
                                             normal_source=out[0]["normal_source"])
            ca = stack("cfab_a")
            ds["contact_anisotropy"] = da(ca[..., 0], fm, "1", "contact fabric anisotropy")
            ds["contact_direction"] = da(ca[..., 1], fm, "rad", "contact fabric major direction")
            ds["stress"] = tensor_da(stack("stress"), fm, "Pa", "Love-Weber stress (compression positive)")
        ds.attrs.update(velocities=self.velocities, mean_diameter=d_mean,
                        triangles=self.triangles if isinstance(self.triangles, str) else "fixed",
                        void_method=str(self.void_method))
        return ds


def _shoelace(v):
    x, y = v[:, 0], v[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
