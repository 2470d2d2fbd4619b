"""The analysis of a run: bands, masks and local measures of every frame -> ``local.nc``.

    >>> from dembench.measure.analysis import RunAnalysis, analyse_run
    >>> analyse_run("outputs/biaxial/2026-12-16_13-00-00")     # local.nc, figure, recording
    >>> local = RunAnalysis(exact_every=5).compute(trajectory, series)   # no files

The steps (documented with their rules in docs/local-measures.md, "The run
analysis"):

1. **Detection** at ``mask_frame`` (the last frame by default):
   :class:`BandDetector` on |particle rotation| since the first frame
   (``field="rotation"``; ``"strain"`` uses the total shear strain from the
   first frame instead), up to ``max_bands`` bands: the run's bands, named
   A, B, ... by increasing direction.
2. **Tracking**: each band is followed from there through every frame,
   backwards and forwards, its line at one frame seeding the detector's
   refinement at the next (:meth:`RunAnalysis.detect`). A band counts as
   *formed* from the first frame after which it is tracked at every frame
   with a profile peak at least ``formed_contrast`` times the background.
3. **Masks** (:func:`band_masks`) over the band cores at ``mask_frame``,
   attached to particles, so they are measured at every frame; only on the
   bands still shearing over the last frames (``active_fraction``); widened
   (up to the full band width) until their union holds ``min_particles`` particles.
4. **Measures** (:class:`LocalMeasures`) of every frame in each mask, each
   band and the union, clipped to the stored specimen outline.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
import warnings
from pathlib import Path

import numpy as np
import xarray as xr
from scipy.spatial import cKDTree

from dembench import __version__
from dembench.geometry import world_vertices
from dembench.io import ragged_offsets, read_frame
from ._common import MeasureError, check_choice, check_scalar, da
from .bands import BandDetector
from .kinematics import shear_strain_field
from .local import MAX_MASKS, LocalMeasures
from .masks import band_masks
from .trajectory import Shapes, shapes_from_dataset
from .triangles import delaunay_triangles
from .voids import exact_solid_area, rasterize_counts

DETECTION_PARTICLES = 6000
LOCAL_FILE = "local.nc"
STATUS_FILE = "analysis.json"
FORMAT = 2     # bumped when local.nc changes meaning; part of the up-to-date key (2: active bands only)
COORDINATE_NAMES = {"frame": "frame index (as in trajectory.nc and global.nc)",
                    "band": "band name (A, B, ... by increasing direction at the mask frame)",
                    "mask": "mask name (band name and arm number)",
                    "mask_band": "band the mask belongs to", "xy": "cartesian component",
                    "i": "tensor row", "j": "tensor column"}


class RunAnalysis:
    """Parameters of the run analysis (constructor) and the analysis itself (:meth:`compute`).

    Parameters
    ----------
    field : {"rotation", "strain"}
        Per-particle field the bands are detected in: |rotation| since the
        first frame (default: stable on real runs), or the total shear strain
        lambda1 - lambda2 from the first frame (docs explain the choice).
    max_bands : int, 1..3
    mask_frame : int
        Frame whose bands define the run's bands and masks (negative counts
        from the end; default the last).
    width_fraction : float in (0, 1]
        Mask width as a fraction of the band width (FWHM), before widening.
    min_particles : int
        Particles the union of the masks must hold; masks are widened in
        steps of 0.1 of the band width, up to the full width, until it does.
    min_mask_particles : int
        A mask with fewer particles is dropped.
    edge_margin : float, mean diameters
        Distance kept between masks and the specimen outline.
    crossing_margin : float, mean diameters
        Distance kept between a mask and the full width of any other band
        (the crossing of an X), see :func:`band_masks`.
    active_fraction : float in [0, 1]
        A band keeps its masks only while it is *active*: its masks'
        accumulated shear over the last ``active_window`` of the frames is at
        least this fraction of the most sheared band's (0 keeps every band).
        Why 0.5: on the accuracy study's runs one arm of the X carries the
        shear at the plateau (0.41-0.51 over 10-15 %) and the other 0.03-0.13;
        the latter is 0.06-0.07 denser, and its share of the union, set by
        where its masks fit, moved e_s by up to 0.026 (docs/local-measures.md,
        "Measurement-side knobs").
    active_window : float in (0, 1]
        Fraction of the frames, the last ones, over which the shear is compared.
    formed_contrast : float, > 1
        Peak / background of the band's field profile from which it counts as formed.
    match_tolerance : float, degree
        Largest turn of a tracked band from one frame to the next.
    pixels_per_diameter : float
        Raster resolution of the void ratios.
    triangles : {"delaunay", "sized"}
        Reference triangles of the shear rates (:class:`LocalMeasures`);
        ``"sized"`` has edges of ``triangle_size`` mean diameters.
    triangle_size : float, mean diameters
    exact_every : int, >= 0
        Exact clipping as a check on every k-th frame and the last (0: never).
    fabric : bool
        Contact and orientation fabric (optional, the costly part).
    velocities : {"finite_difference", "stored"}
        See :class:`LocalMeasures`; differences of positions between frames
        integrate the accumulated strain exactly for a steady flow, stored
        velocities carry the particles' vibrations.
    """

    def __init__(self, field: str = "rotation", max_bands: int = 2, mask_frame: int = -1,
                 width_fraction: float = 0.6, min_particles: int = 150,
                 min_mask_particles: int = 30, edge_margin: float = 1.5,
                 crossing_margin: float = 0.0, active_fraction: float = 0.5,
                 active_window: float = 1.0 / 3.0,
                 formed_contrast: float = 3.0, match_tolerance: float = 10.0,
                 pixels_per_diameter: float = 32.0, triangles: str = "delaunay",
                 triangle_size: float = 2.0, exact_every: int = 10, fabric: bool = True,
                 velocities: str = "finite_difference"):
        self.field = check_choice(field, "field", {"rotation", "strain"})
        self.max_bands = check_scalar(max_bands, "max_bands", 1, MAX_MASKS // 2, integer=True)
        self.mask_frame = check_scalar(mask_frame, "mask_frame", integer=True)
        self.width_fraction = check_scalar(width_fraction, "width_fraction", 0.0, 1.0, low_inclusive=False)
        self.min_particles = check_scalar(min_particles, "min_particles", 0, integer=True)
        self.min_mask_particles = check_scalar(min_mask_particles, "min_mask_particles", 3, integer=True)
        self.edge_margin = check_scalar(edge_margin, "edge_margin", 0.0)
        self.crossing_margin = check_scalar(crossing_margin, "crossing_margin", 0.0)
        self.active_fraction = check_scalar(active_fraction, "active_fraction", 0.0, 1.0)
        self.active_window = check_scalar(active_window, "active_window", 0.0, 1.0, low_inclusive=False)
        self.formed_contrast = check_scalar(formed_contrast, "formed_contrast", 1.0, low_inclusive=False)
        self.match_tolerance = check_scalar(match_tolerance, "match_tolerance", 0.0, 90.0,
                                            low_inclusive=False)
        self.pixels_per_diameter = check_scalar(pixels_per_diameter, "pixels_per_diameter", 2.0, 2000.0)
        self.triangles = check_choice(triangles, "triangles", {"delaunay", "sized"})
        self.triangle_size = check_scalar(triangle_size, "triangle_size", 0.0, low_inclusive=False)
        self.exact_every = check_scalar(exact_every, "exact_every", 0, integer=True)
        self.fabric = bool(fabric)
        self.velocities = check_choice(velocities, "velocities", {"stored", "finite_difference"})

    def options(self) -> dict:
        """The parameters as a plain dict (stored in local.nc and in the up-to-date key)."""
        return {k: getattr(self, k) for k in (
            "field", "max_bands", "mask_frame", "width_fraction", "min_particles",
            "min_mask_particles", "edge_margin", "crossing_margin", "active_fraction",
            "active_window", "formed_contrast",
            "match_tolerance", "pixels_per_diameter", "triangles", "triangle_size", "exact_every",
            "fabric", "velocities")}

    # ------------------------------------------------------------------ steps

    def detect(self, positions, angles, mask_frame: int, progress=None):
        """The run's bands, found at ``mask_frame`` and tracked through every frame.

        ``positions`` (F, N, 2) m and ``angles`` (F, N) rad of all frames.
        :class:`BandDetector` (Hough search) finds the bands at the mask
        frame; they are named A, B, ... by increasing direction. From there
        each band is followed frame by frame, backwards to the first frame and
        forwards to the last: the refinement starts from the band's line at
        the neighbouring frame instead of a Hough search. A track ends (the
        band is not detected at that frame nor beyond) when the refined line
        is lost (no profile) or turns by more than ``match_tolerance`` in one
        frame. The Hough and profile bin is fixed for the run (1.5 x the
        median nearest-neighbour distance at the first frame); above
        ``DETECTION_PARTICLES`` particles every k-th one is used, which bounds
        the cost without changing the lines (the votes and profiles are
        means over thousands of particles either way).

        Returns
        -------
        (list of per-frame dicts of the tracked bands, NaN where not detected;
        list of band names)
        """
        nf = positions.shape[0]
        x0, a0 = positions[0], angles[0]
        stride = max(1, int(np.ceil(x0.shape[0] / DETECTION_PARTICLES)))
        sub = slice(None, None, stride)
        nn, _ = cKDTree(x0[sub]).query(x0[sub], k=2) if x0.shape[0] >= 2 else (np.ones((1, 2)), None)
        det = BandDetector(max_bands=self.max_bands, bin_width=1.5 * float(np.median(nn[:, 1])))
        tri0 = delaunay_triangles(x0).triangles if self.field == "strain" else None

        def field(k):
            if self.field == "rotation":
                values = np.abs(angles[k] - a0)
            else:
                values = shear_strain_field(x0, positions[k], tri0).shear_strain.values
            x, values = np.ascontiguousarray(positions[k][sub]), np.ascontiguousarray(values[sub])
            ok = x.shape[0] >= 10 and np.isfinite(values).any() and np.nanmax(values) > 0
            return x, values, ok

        x, v, ok = field(mask_frame)
        ref = det.detect(x, v) if ok else _no_bands()
        order = np.argsort(ref["direction"], kind="stable")
        ref = {k: (val[order] if isinstance(val, np.ndarray) else val) for k, val in ref.items()}
        nb = order.size
        labels = [chr(ord("A") + k) for k in range(nb)]
        out = [None] * nf
        out[mask_frame] = ref
        if progress is not None:
            progress(1)
        for frames in (range(mask_frame - 1, -1, -1), range(mask_frame + 1, nf)):
            seed = ref
            for k in frames:
                x, v, ok = field(k)
                res = _nan_bands(nb)
                alive = np.isfinite(seed["direction"])
                if ok and alive.any():
                    got = det.detect(x, v, seeds={key: seed[key][alive] for key in
                                                  ("centre", "direction", "width")})
                    for j, b in enumerate(np.flatnonzero(alive)):
                        lost = not (np.isfinite(got["width"][j]) and got["width"][j] > 0) or \
                            _angle_difference(got["direction"][j], seed["direction"][b]) > self.match_tolerance
                        if not lost:
                            for key, val in got.items():
                                if isinstance(val, np.ndarray):
                                    res[key][b] = val[j]
                res["threshold"] = float(np.nan if not ok else got["threshold"] if alive.any() else np.nan)
                out[k] = seed = res
                if progress is not None:
                    progress(1)
        return out, labels

    def track(self, tracked, labels) -> xr.Dataset:
        """Per-frame geometry of the tracked bands as a Dataset (frame, band)."""
        nf, nb = len(tracked), len(labels)
        geo = {k: np.array([t[k] for t in tracked]).reshape(nf, nb) for k in ("direction", "inclination", "width")}
        pts = {k: np.array([t[k] for t in tracked]).reshape(nf, nb, 2) for k in ("centre", "start", "end")}
        pk = np.array([t["peak"] for t in tracked]).reshape(nf, nb)
        bg = np.array([t["background"] for t in tracked]).reshape(nf, nb)
        with np.errstate(divide="ignore", invalid="ignore"):
            contrast = np.where(bg > 0, pk / bg, np.where(pk > 0, np.inf, np.nan))
        detected = np.isfinite(geo["direction"])
        good = detected & (contrast >= self.formed_contrast)
        formed_frame = np.full(nb, -1, dtype=np.int64)
        formed = np.zeros((nf, nb), dtype=bool)
        for b in range(nb):
            bad = np.flatnonzero(~good[:, b])
            first = 0 if bad.size == 0 else bad[-1] + 1
            if first < nf:
                formed_frame[b] = first
                formed[first:, b] = True
        fb = ("frame", "band")
        ds = xr.Dataset(coords={"frame": np.arange(nf), "band": labels})
        ds["band_direction_deg"] = da(geo["direction"], fb, "degree",
                                      "detected band centreline direction from the x axis")
        ds["band_inclination"] = da(geo["inclination"], fb, "degree",
                                    "detected band inclination to the sigma3 (x) direction")
        ds["band_width"] = da(geo["width"], fb, "m", "detected band width (FWHM of the field)")
        ds["band_contrast"] = da(contrast, fb, "1", "peak / background of the field across the band")
        for k, v in pts.items():
            ds[f"band_{k}"] = da(v, fb + ("xy",), "m", f"{k} of the detected band centreline")
        ds["band_detected"] = da(detected.astype(np.int8), fb, "1",
                                 "the band is tracked at the frame (followed from the mask frame)")
        ds["band_formed"] = da(formed.astype(np.int8), fb, "1",
                               f"tracked with contrast >= {self.formed_contrast} at this and every later frame")
        ds["formed_frame"] = da(formed_frame, ("band",), "1", "first frame of the formed band (-1: never)")
        ds["field_threshold"] = da(np.array([t["threshold"] for t in tracked]),
                                   ("frame",), "rad" if self.field == "rotation" else "1",
                                   "Otsu threshold of the detection field")
        return ds

    def masks(self, ref_bands, labels, positions, outline, d_mean, keep=None):
        """Masks over the run's bands at the mask frame, widened to ``min_particles``.

        ``keep``: the band names that get masks (default all).
        """
        wf = self.width_fraction
        while True:
            found = band_masks(ref_bands, positions, outline, d_mean, labels=labels, width_fraction=wf,
                               edge_margin=self.edge_margin, min_mask_particles=self.min_mask_particles,
                               crossing_margin=self.crossing_margin)
            found = [(b, m) for b, m in found if keep is None or b in keep]
            count = sum(int(m.contains(positions, positions).sum()) for _, m in found)
            if count >= self.min_particles or wf >= 1.0:
                return found, wf, count
            wf = min(1.0, round(wf + 0.1, 6))

    def band_shear(self, trajectory, found) -> dict:
        """{band: |accumulated shear of its masks| over the last ``active_window`` of the frames}."""
        nf = trajectory.sizes["frame"]
        k0 = min(nf - 2, int(np.floor((1.0 - self.active_window) * (nf - 1))))
        lm = LocalMeasures([m for _, m in found], bands=[b for b, _ in found], velocities=self.velocities,
                           triangles=self.triangles, triangle_size=self.triangle_size,
                           void_method=None, specimen=None, fabric=False)
        g = lm.run(trajectory, frames=list(range(k0, nf))).band_gamma
        return {str(b): abs(float(g.values[-1, j] - g.values[0, j])) for j, b in enumerate(g.band.values)}

    def compute(self, trajectory: xr.Dataset, series: xr.Dataset | None = None, progress=None) -> xr.Dataset:
        """The local dataset of a trajectory (and its global series, for the axial strain).

        ``progress``: callable receiving a number of finished work units (2
        per frame: detection and measures), e.g. a tqdm bar's ``update``.
        """
        if "boundary_count" not in trajectory.variables:
            raise MeasureError("trajectory: no stored specimen outline ('boundary'); the run "
                               "analysis clips to the outline (docs/local-measures.md)")
        nf = trajectory.sizes["frame"]
        if nf < 1:
            raise MeasureError("trajectory: no frames")
        kf = self.mask_frame % nf if -nf <= self.mask_frame < nf else None
        if kf is None:
            raise MeasureError(f"mask_frame: {self.mask_frame} is outside [{-nf}, {nf - 1}]")
        shapes = shapes_from_dataset(trajectory)
        d = shapes.mean_diameter
        timing = {}
        t0 = time.perf_counter(), time.process_time()
        tracked, labels = self.detect(np.asarray(trajectory["position"].values, dtype=np.float64),
                                      np.asarray(trajectory["angle"].values, dtype=np.float64), kf, progress)
        geometry = self.track(tracked, labels)
        ref = tracked[kf]
        timing["detection"] = _since(t0)
        fr = read_frame(trajectory, kf)
        found, wf, count = self.masks(ref, labels, fr.positions, fr.boundary, d)
        notes, left_out = [], []
        shear = {}
        if found and nf >= 2 and len({b for b, _ in found}) > 1:
            shear = self.band_shear(trajectory, found)
            top = max(shear.values())
            keep = [b for b in shear if shear[b] >= self.active_fraction * top]
            if len(keep) < len(shear):
                found, wf, count = self.masks(ref, labels, fr.positions, fr.boundary, d, keep=keep)
                left_out.append("inactive band(s) without masks: " + ", ".join(
                    f"{b} (shear {shear[b]:.3g} over the last {self.active_window:.2g} of the frames, "
                    f"< {self.active_fraction:g} x {top:.3g})" for b in shear if b not in keep))
        if not found:
            notes.append(f"no mask: {len(labels)} band(s) detected at frame {kf}, none "
                         f"leaves room for a mask of {self.min_mask_particles} particles")
        elif count < self.min_particles:
            notes.append(f"the masks hold {count} particles at frame {kf}, fewer than "
                         f"min_particles = {self.min_particles} even at the full band width: "
                         f"band values fluctuate more")
        for n in notes:
            warnings.warn(f"run analysis: {n}", stacklevel=2)
        notes = left_out + notes      # leaving an inactive band out is the rule, not a warning
        t0 = time.perf_counter(), time.process_time()
        if found:
            lm = LocalMeasures([m for _, m in found], bands=[b for b, _ in found],
                               velocities=self.velocities, void_method="raster",
                               triangles=self.triangles, triangle_size=self.triangle_size,
                               exact_every=self.exact_every,
                               pixels_per_diameter=self.pixels_per_diameter, fabric=self.fabric)
            if self.velocities == "stored" and "velocity" not in trajectory.variables:
                raise MeasureError("velocities: 'stored' needs a 'velocity' variable")
            local = lm.run(trajectory, progress=None if progress is None else lambda k: progress(1))
            masks_def = _mask_definitions(found)
        else:
            local = _specimen_only(trajectory, shapes, self.pixels_per_diameter, self.exact_every, progress)
            masks_def = xr.Dataset()
        timing["measures"] = _since(t0)
        ds = xr.merge([geometry, local, masks_def], compat="override", join="outer")
        ds.attrs = dict(local.attrs)
        ds["band_width_d"] = da(ds["band_width"].values / d, ("frame", "band"), "1",
                                "detected band width in mean particle diameters")
        in_masks = {b for b, _ in found}
        ds["band_active"] = da(np.array([b in in_masks for b in labels], dtype=np.int8), ("band",), "1",
                               "the band has masks (active: enough shear over the last frames, "
                               "see active_fraction, and room for a mask)")
        ds["band_active_shear"] = da(np.array([shear.get(b, np.nan) for b in labels]), ("band",), "1",
                                     "accumulated shear of the band's masks over the last active_window "
                                     "of the frames (NaN: not tested)")
        ds = _frame_coordinates(ds, trajectory, series)
        for name, long_name in COORDINATE_NAMES.items():
            if name in ds.variables:
                ds[name].attrs.update(units="1", long_name=long_name)
        formed_eps = [float(ds.axial_strain.values[f]) if f >= 0 else np.nan for f in ds.formed_frame.values]
        ds["formed_axial_strain"] = da(np.array(formed_eps), ("band",), "1",
                                       "axial strain at which the band counts as formed")
        ds.attrs.update({
            "Conventions": "CF-1.8", "title": "dembench local measures of a run (bands, masks, eq. 4)",
            "dembench_version": __version__, "source": "dembench.measure.analysis.RunAnalysis",
            "mean_diameter": d, "mask_frame": int(kf), "mask_width_fraction": wf,
            "mask_particles_at_mask_frame": int(count), "notes": "; ".join(notes),
            "options": json.dumps(self.options(), sort_keys=True),
            "time_detection_s": timing["detection"][0], "cpu_detection_s": timing["detection"][1],
            "time_measures_s": timing["measures"][0], "cpu_measures_s": timing["measures"][1],
        })
        return ds


def _since(t0):
    return time.perf_counter() - t0[0], time.process_time() - t0[1]


def _nan_bands(nb) -> dict:
    return dict(**{k: np.full((nb, 2), np.nan) for k in ("centre", "start", "end")},
                **{k: np.full(nb, np.nan) for k in ("direction", "inclination", "width", "length",
                                                    "peak", "background", "votes", "n_particles")},
                threshold=np.nan)


def _no_bands() -> dict:
    return dict(**{k: np.zeros((0, 2)) for k in ("centre", "start", "end")},
                **{k: np.zeros(0) for k in ("direction", "inclination", "width", "peak", "background")},
                threshold=np.nan)


def _angle_difference(a, b):
    """Acute difference of directions in degrees (mod 180)."""
    d = np.abs(np.asarray(a) - np.asarray(b)) % 180.0
    return np.minimum(d, 180.0 - d)


def _mask_definitions(found) -> xr.Dataset:
    kmax = max(len(m.particle_ids) for _, m in found)
    ids = np.full((len(found), kmax), -1, dtype=np.int64)
    for j, (_, m) in enumerate(found):
        ids[j, :len(m.particle_ids)] = m.particle_ids
    return xr.Dataset({
        "mask_particle_ids": da(ids, ("mask", "mask_vertex"), "1",
                                "vertex particles of the mask polygon in order (-1 padding)"),
        "mask_axis_ids": da(np.stack([m.axis_ids for _, m in found]), ("mask", "axis_end"), "1",
                            "the two particles whose connecting vector is the band direction"),
    }, coords={"mask": [m.name for _, m in found]})


def _specimen_only(trajectory, shapes: Shapes, ppd, exact_every, progress) -> xr.Dataset:
    """The specimen void ratio alone (raster, exact on a subset), when there is no mask."""
    nf = trajectory.sizes["frame"]
    off, boff = ragged_offsets(trajectory), ragged_offsets(trajectory, "boundary_count")
    h = shapes.mean_diameter / ppd
    nvp = shapes.n_vertices[shapes.shape_index].astype(np.int64)
    e = np.full(nf, np.nan)
    e_exact = np.full(nf, np.nan)
    times = np.zeros(nf)
    import shapely

    for k in range(nf):
        fr = read_frame(trajectory, k, off, boff)
        times[k] = fr.time
        verts = world_vertices(shapes.local_vertices, shapes.n_vertices, shapes.shape_index,
                               fr.positions, fr.angles)
        b = fr.boundary
        c = rasterize_counts(verts, nvp, [[b]], h, (*b.min(axis=0), *b.max(axis=0)))
        e[k] = c[2] / c[3] if c[3] else np.nan
        if exact_every and (k % exact_every == 0 or k == nf - 1):
            S = shapely.Polygon(b)
            vs = exact_solid_area(verts, nvp, shapes.particle_area, S if S.is_valid else shapely.make_valid(S))
            e_exact[k] = (S.area - vs) / vs
        if progress is not None:
            progress(1)
    return xr.Dataset({
        "time": da(times, ("frame",), "s", "time"),
        "e": da(e, ("frame",), "1", "specimen void ratio within the outline (raster); same region "
                                   "as global.nc void_ratio"),
        "e_exact": da(e_exact, ("frame",), "1", "specimen void ratio (exact clipping)"),
    }, coords={"frame": np.arange(nf)})


def _frame_coordinates(ds, trajectory, series):
    nf = ds.sizes["frame"]
    eps = None
    if series is not None and "axial_strain" in series and series.sizes.get("frame") == nf:
        eps = np.asarray(series["axial_strain"].values, dtype=np.float64)
    if eps is None:
        off = ragged_offsets(trajectory, "boundary_count")
        h = np.array([np.ptp(np.asarray(trajectory["boundary"][int(off[k]):int(off[k + 1]), 1].values))
                      for k in range(nf)])
        eps = (h[0] - h) / h[0]
    ds = ds.assign_coords(axial_strain=("frame", eps))
    if "step" in trajectory.variables:
        ds["step"] = da(np.asarray(trajectory["step"].values), ("frame",), "1", "time step number")
    ds["axial_strain"].attrs.update(units="1", long_name="axial strain (H0 - H) / H0, compression positive")
    return ds


# --------------------------------------------------------------------------- run directories

def _run_key(run_dir: Path, options: dict) -> str:
    from dembench.io import sizes

    n = sizes(run_dir / "trajectory.nc")
    text = json.dumps({"options": options, "frames": n, "format": FORMAT, "version": __version__},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def analyse_run(run_dir, force: bool = False, progress=None, figure: bool = True,
                recording: bool = True, record_every: int = 1, rotation_range: float = 0.3,
                **options) -> dict:
    """Analyse a run directory: ``local.nc``, and the figure and recording that show it.

    Idempotent: when ``analysis.json`` says that ``local.nc`` was made from the
    same trajectory (frame count) with the same options by this version, and
    the outputs asked for exist, nothing is redone (``force`` redoes it).
    Every file is written under a temporary name and renamed.

    Parameters
    ----------
    run_dir : a run directory with ``trajectory.nc`` (and ``global.nc``)
    force : redo even when up to date
    progress : None (a bar on a terminal), True or False
    figure : write ``biaxial.png`` with the local panels
    recording : write ``run.rrd`` with the analysis views (every ``record_every``-th frame)
    rotation_range : rad, colour range of the particle rotations in the recording
    **options : :class:`RunAnalysis` parameters

    Returns
    -------
    dict: the content of ``analysis.json`` (key, options, outputs, timings, notes).
    """
    from dembench.io import open_series, open_trajectory

    run_dir = Path(run_dir)
    if not (run_dir / "trajectory.nc").exists():
        raise FileNotFoundError(f"{run_dir}: no trajectory.nc (the run analysis needs the stored frames)")
    ra = RunAnalysis(**options)
    key = _run_key(run_dir, dict(ra.options(), record_every=int(record_every),
                                 rotation_range=float(rotation_range)))
    status_path = run_dir / STATUS_FILE
    wanted = [LOCAL_FILE] + (["biaxial.png"] if figure else []) + (["run.rrd"] if recording else [])
    if not force and status_path.exists():
        old = json.loads(status_path.read_text())
        if old.get("key") == key and all(w in old.get("outputs", []) and (run_dir / w).exists()
                                         for w in wanted):
            return dict(old, skipped=True)
    t_all = time.perf_counter(), time.process_time()
    load0 = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    series = open_series(run_dir / "global.nc") if (run_dir / "global.nc").exists() else None
    traj = open_trajectory(run_dir / "trajectory.nc")
    try:
        nf = traj.sizes["frame"]
        bar = _bar(progress, 2 * nf)
        try:
            local = ra.compute(traj, series, progress=None if bar is None else bar.update)
        finally:
            if bar is not None:
                bar.close()
        local.attrs["run_key"] = key
        _write_netcdf(local, run_dir / LOCAL_FILE)
        timings = {"detection": [local.attrs["time_detection_s"], local.attrs["cpu_detection_s"]],
                   "measures": [local.attrs["time_measures_s"], local.attrs["cpu_measures_s"]]}
        outputs = [LOCAL_FILE]
        if figure:
            t0 = time.perf_counter(), time.process_time()
            from dembench.viz.biaxial_figure import run_figure

            run_figure(run_dir / "biaxial.png", traj, series, local)
            timings["figure"] = list(_since(t0))
            outputs.append("biaxial.png")
        if recording:
            t0 = time.perf_counter(), time.process_time()
            from dembench.viz.recording import record_run

            record_run(run_dir / "run.rrd", traj, series, local, every=record_every,
                       rotation_range=rotation_range, recording_id=run_dir.resolve().name)
            timings["recording"] = list(_since(t0))
            outputs.append("run.rrd")
    finally:
        traj.close()
        if series is not None:
            series.close()
    timings["total"] = list(_since(t_all))
    status = {"key": key, "options": ra.options(), "record_every": int(record_every),
              "outputs": outputs, "n_frames": int(nf), "timings_wall_cpu_s": timings,
              "load_average_at_start": load0, "notes": local.attrs.get("notes", ""),
              "dembench_version": __version__}
    from dembench.io import write_json_atomic

    write_json_atomic(status_path, status)
    return status


def _bar(progress, total):
    from tqdm import tqdm

    disable = None if progress is None else not progress
    return tqdm(total=total, unit="frame", mininterval=1.0, disable=disable, dynamic_ncols=True,
                desc="analysis")


def _write_netcdf(ds: xr.Dataset, path: Path):
    tmp = path.with_name(path.name + ".tmp")
    enc = {}
    for name, var in ds.variables.items():
        if var.dtype.kind == "f" and var.ndim:
            enc[name] = {"zlib": True, "complevel": 4}
        if var.dtype == bool:
            raise MeasureError(f"{name}: boolean variables are stored as int8")
    ds.to_netcdf(tmp, engine="netcdf4", encoding=enc)
    os.replace(tmp, path)


def open_run(path) -> xr.DataTree:
    """A run directory's data as one lazily opened xarray DataTree.

    Groups ``global`` (global.nc), ``local`` (local.nc, when the run has been
    analysed) and ``trajectory`` (trajectory.nc, cut to its complete frames),
    each with the ``frame`` dimension and ``axial_strain`` as its coordinate.
    Close it (``tree.close()`` or ``with``) when done.

    >>> run = dembench.open_run("outputs/biaxial/2026-12-16_13-00-00")
    >>> run["local"]["e_s"].plot(x="axial_strain")
    """
    from dembench.io import open_series, open_trajectory

    p = Path(path)
    if not (p / "trajectory.nc").exists() and not (p / "global.nc").exists():
        raise FileNotFoundError(f"{p}: neither trajectory.nc nor global.nc; not a run directory")
    parts, files = {}, []
    if (p / "global.nc").exists():
        g = open_series(p / "global.nc")
        files.append(g)
        parts["global"] = g.assign_coords(frame=np.arange(g.sizes["frame"]))
    if (p / LOCAL_FILE).exists():
        loc = xr.open_dataset(p / LOCAL_FILE, engine="netcdf4")
        files.append(loc)
        parts["local"] = loc
    if (p / "trajectory.nc").exists():
        t = open_trajectory(p / "trajectory.nc")
        files.append(t)
        parts["trajectory"] = t.assign_coords(frame=np.arange(t.sizes["frame"]))
    eps = None
    if "global" in parts and "axial_strain" in parts["global"]:
        eps = parts["global"]["axial_strain"].variable
    elif "local" in parts:
        eps = parts["local"]["axial_strain"].variable
    for name, ds in parts.items():
        if eps is None or ds.sizes.get("frame") != eps.shape[0]:
            continue
        if "axial_strain" in ds.variables:
            parts[name] = ds.set_coords("axial_strain")
        else:
            parts[name] = ds.assign_coords(axial_strain=eps)
    tree = xr.DataTree.from_dict(parts)

    def close():
        for f in files:
            f.close()

    tree.set_close(close)
    return tree
