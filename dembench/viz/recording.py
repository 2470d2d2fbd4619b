"""Rerun recordings (``run.rrd``) of a biaxial test, written straight to a file.

Timelines: ``step`` (sequence), ``sim_time`` (duration) and ``axial_microstrain``
(sequence: the axial strain in units of 1e-6, since rerun timelines are
integers or times), all set for every logged frame.

Entities, each logged as one batch (one array) per logged frame:

``specimen/particles``
    every particle as a closed line strip, coloured by its rotation since the
    start of shearing through a diverging colour map fixed to
    +-``rotation_range`` (so colours compare across frames; the paper's Fig. 1b);
``specimen/boundary``
    the specimen outline (platens and membrane), closed;
``specimen/grid``
    a grid painted on the first frame and carried by the particles (Fig. 1a);
``specimen/max_shear``
    one segment per reference triangle along its slipping maximum-shear
    direction, its length the shear rate of the interval ending at the frame
    (Fig. 1c);
``specimen/bands``
    the detected band centrelines, labelled with the band names;
``specimen/masks``
    the mask polygons, through their vertex particles, so they follow them;
``series/...``
    Scalars: ``stress_ratio``, ``volumetric_strain``, ``axial_strain``,
    ``void_ratio/global`` and ``void_ratio/band`` (e of the specimen region and
    e_s of the masks' union), ``shear_strain/band`` (gamma_s).

The live recording of a run (:class:`Recording` fed by the run loop) has the
particles, the outline and the global series; :func:`record_run` writes the
complete one from a run directory after the analysis. Only every
``every``-th frame is logged. A recording cannot be appended to after its
writer has closed; a resumed run writes it anew by replaying the stored frames
(``dembench.io.read_frame``) before continuing.
"""

from __future__ import annotations

import os

import numpy as np

from ..frame import Frame
from ..geometry import world_vertices

SERIES = {"stress_ratio": "stress ratio sigma1 / sigma3",
          "volumetric_strain": "volumetric strain (compression positive)",
          "axial_strain": "axial strain (compression positive)",
          "void_ratio/global": "void ratio of the specimen region",
          "void_ratio/band": "void ratio of the band (masks' union)",
          "shear_strain/band": "accumulated local shear strain of the band"}
# measure name -> series entity (the measures dict of a frame uses these names)
SERIES_SOURCE = {"stress_ratio": "stress_ratio", "volumetric_strain": "volumetric_strain",
                 "axial_strain": "axial_strain", "void_ratio/global": "void_ratio",
                 "void_ratio/band": "e_s", "shear_strain/band": "gamma_s"}
VIEWS = ("stress_ratio", "volumetric_strain", "void_ratio", "shear_strain")


def rotation_colors(rotation, rotation_range: float, cmap: str = "coolwarm") -> np.ndarray:
    """(N, 3) uint8 colours of rotations (rad) through ``cmap`` over [-range, range]."""
    import matplotlib

    t = 0.5 + 0.5 * np.clip(np.asarray(rotation, dtype=np.float64) / rotation_range, -1.0, 1.0)
    rgba = matplotlib.colormaps[cmap](t)
    return np.round(255.0 * rgba[:, :3]).astype(np.uint8)


def closed_strips(local_vertices, n_vertices, shape_index, position, angle) -> list:
    """Closed outlines of the particles: a list of (n_i + 1, 2) float32 arrays, m."""
    nv = np.asarray(n_vertices, dtype=np.int64)
    si = np.asarray(shape_index, dtype=np.int64)
    wv = world_vertices(np.asarray(local_vertices, dtype=np.float64), nv, si,
                        np.asarray(position, dtype=np.float64), np.asarray(angle, dtype=np.float64))
    per = nv[si]
    if np.all(per == per[0]):
        k = int(per[0])
        closed = np.concatenate([wv[:, :k], wv[:, :1]], axis=1).astype(np.float32)
        return list(closed)
    return [np.vstack([wv[i, :per[i]], wv[i, :1]]).astype(np.float32) for i in range(len(si))]


class Recording:
    """Write a rerun recording of a run to ``path``.

    Parameters
    ----------
    path : output .rrd file (replaced if it exists)
    static : dict of ``BiaxialTest.static()`` (shapes; ``initial_angle`` is the
        rotation reference unless ``reference_angle`` is given)
    every : log every ``every``-th frame index
    rotation_range : rad; rotations beyond +-range get the end colours
    recording_id : fixed id (e.g. the run directory name) so that a resumed run
        writes the same recording
    """

    def __init__(self, path, static: dict, every: int = 1, rotation_range: float = 0.3,
                 reference_angle=None, application_id: str = "dembench-biaxial",
                 recording_id: str | None = None, blueprint: bool = True):
        import rerun as rr

        if int(every) < 1:
            raise ValueError(f"every = {every!r}: must be >= 1")
        if not rotation_range > 0.0:
            raise ValueError(f"rotation_range = {rotation_range!r} rad: must be > 0")
        self.path = os.fspath(path)
        self.every = int(every)
        self.rotation_range = float(rotation_range)
        self._lv = np.asarray(static["local_vertices"], dtype=np.float64)
        self._nv = np.asarray(static["n_vertices"], dtype=np.int64)
        self._si = np.asarray(static["shape_index"], dtype=np.int64)
        ref = reference_angle if reference_angle is not None else static.get("initial_angle")
        self._ref = None if ref is None else np.asarray(ref, dtype=np.float64)
        self._rr = rr
        self._rec = rr.RecordingStream(application_id, recording_id=recording_id)
        self._rec.save(self.path)
        self.n_logged = 0
        if blueprint:
            self._send_blueprint()
        for name, label in SERIES.items():
            self._rec.log(f"series/{name}", rr.SeriesLines(names=label), static=True)

    def _send_blueprint(self):
        rrb = self._rr.blueprint
        bp = rrb.Blueprint(rrb.Horizontal(
            rrb.Spatial2DView(origin="specimen", name="specimen"),
            rrb.Vertical(*[rrb.TimeSeriesView(origin=f"series/{n}", name=n.replace("_", " "))
                           for n in VIEWS])))
        self._rec.send_blueprint(bp)

    def log(self, frame_index: int, frame: Frame, measures: dict | None = None,
            views: dict | None = None, force: bool = False) -> bool:
        """Log ``frame`` (a :class:`~dembench.frame.Frame` with ``step``) if ``frame_index`` is
        a multiple of ``every`` (or ``force``).

        ``measures`` supplies the series (keys of :data:`SERIES_SOURCE`: the
        global measures' names and ``e_s``, ``gamma_s``); the frame's attributes of
        the same names (``axial_strain``, ``volumetric_strain``) are used when it lacks them. ``views`` adds the analysis
        entities: ``grid`` (list of (S, 2) polylines, NaN-separated), ``max_shear``
        ((T, 2, 2) segments) and ``max_shear_rate`` ((T,) for the colours),
        ``bands`` ((B, 2, 2) centrelines) with ``band_names``, ``masks``
        (list of (K, 2) polygons) with ``mask_names``. Returns whether the frame
        was logged.
        """
        if self._rec is None:
            raise ValueError(f"{self.path}: recording is closed")
        if int(frame_index) % self.every and not force:
            return False
        rr, rec = self._rr, self._rec
        measures = measures or {}
        rec.set_time("step", sequence=int(frame.step))
        rec.set_time("sim_time", duration=float(frame.time))
        eps = measures.get("axial_strain", frame.axial_strain)
        if eps is not None and np.isfinite(eps):
            rec.set_time("axial_microstrain", sequence=int(round(1e6 * float(eps))))
        angle = np.asarray(frame.angles, dtype=np.float64)
        rot = angle - (self._ref if self._ref is not None else angle)
        strips = padded(closed_strips(self._lv, self._nv, self._si, frame.positions, angle))
        rec.log("specimen/particles",
                rr.LineStrips2D(strips, colors=rotation_colors(rot, self.rotation_range),
                                radii=rr.Radius.ui_points(1.0)))
        if frame.boundary is not None:
            b = np.asarray(frame.boundary, dtype=np.float32)
            rec.log("specimen/boundary",
                    rr.LineStrips2D([np.vstack([b, b[:1]])], colors=[(20, 20, 20)],
                                    radii=rr.Radius.ui_points(2.0)))
        if views:
            self._log_views(views)
        for name, source in SERIES_SOURCE.items():
            v = measures.get(source, getattr(frame, source, None))
            if v is not None and np.isfinite(v):
                rec.log(f"series/{name}", rr.Scalars(float(v)))
        self.n_logged += 1
        return True

    def _log_views(self, views):
        rr, rec = self._rr, self._rec
        if views.get("grid") is not None:
            rec.log("specimen/grid", rr.LineStrips2D(padded(_finite_runs(views["grid"])), colors=[(90, 90, 90)],
                                                    radii=rr.Radius.ui_points(0.6)))
        if views.get("max_shear") is not None:
            seg = np.asarray(views["max_shear"], dtype=np.float32)
            rate = np.asarray(views.get("max_shear_rate", np.ones(len(seg))), dtype=np.float64)
            top = np.nanpercentile(rate, 99) if np.isfinite(rate).any() else 1.0
            t = np.clip(np.nan_to_num(rate / top if top > 0 else rate), 0.0, 1.0)
            colors = np.stack([40 + 215 * t, 40 + 40 * t, 40 + 0 * t], axis=1).astype(np.uint8)
            ok = np.all(np.isfinite(seg), axis=(1, 2))
            rec.log("specimen/max_shear", rr.LineStrips2D(seg[ok], colors=colors[ok],
                                                         radii=rr.Radius.ui_points(1.0)))
        if views.get("bands") is not None:
            b = np.asarray(views["bands"], dtype=np.float32)
            ok = np.all(np.isfinite(b), axis=(1, 2))
            names = np.asarray(views.get("band_names", [str(k) for k in range(len(b))]))
            rec.log("specimen/bands", rr.LineStrips2D(b[ok], labels=list(names[ok]),
                                                     colors=[(0, 160, 60)], radii=rr.Radius.ui_points(2.5)))
        if views.get("masks") is not None:
            strips = [np.vstack([p, p[:1]]).astype(np.float32) for p in views["masks"]]
            rec.log("specimen/masks", rr.LineStrips2D(strips, labels=list(views.get("mask_names", [])),
                                                     colors=[(230, 160, 0)], radii=rr.Radius.ui_points(2.0)))

    def flush(self):
        if self._rec is not None:
            self._rec.flush()

    def close(self):
        if self._rec is not None:
            self._rec.flush()
            self._rec.disconnect()
            self._rec = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def padded(strips) -> np.ndarray:
    """Polylines as one (S, K, 2) float32 array, shorter ones padded by repeating their last point.

    rerun converts such an array in one piece instead of strip by strip (30x faster for
    thousands of particles); the repeated points draw nothing.
    """
    if not len(strips):
        return np.zeros((0, 2, 2), dtype=np.float32)
    k = max(len(s) for s in strips)
    out = np.empty((len(strips), k, 2), dtype=np.float32)
    for i, s in enumerate(strips):
        out[i, :len(s)] = s
        out[i, len(s):] = s[-1]
    return out


def _finite_runs(lines) -> list:
    """Split polylines at NaN samples into their finite runs of at least 2 points (float32)."""
    out = []
    for line in lines:
        ok = np.all(np.isfinite(line), axis=1)
        f = np.concatenate([[False], ok, [False]])
        edges = np.flatnonzero(np.diff(f.astype(np.int8)))
        for a, b in zip(edges[::2], edges[1::2]):
            if b - a >= 2:
                out.append(np.asarray(line[a:b], dtype=np.float32))
    return out


def record_run(path, trajectory, series, local, every: int = 1, rotation_range: float = 0.3,
               recording_id: str | None = None, grid_spacing: float = 3.0) -> dict:
    """Write the complete recording of an analysed run (every ``every``-th frame and the last).

    Parameters
    ----------
    path : the .rrd file; written under a temporary name, then renamed
    trajectory : the run's trajectory Dataset (``dembench.io.open_trajectory``)
    series : its global series Dataset (``open_series``) or None
    local : its local Dataset (``RunAnalysis.compute`` or local.nc)
    every : log every k-th frame
    rotation_range : rad, colour range of the particle rotations
    grid_spacing : painted grid spacing, mean particle diameters

    Returns
    -------
    dict with ``frames`` (the logged frame indices).
    """
    from pathlib import Path

    from dembench.io import ragged_offsets, read_frame, read_static
    from dembench.measure.bands import PaintedGrid, max_shear_segments
    from dembench.measure.kinematics import _gradient_array
    from dembench.measure.triangles import delaunay_triangles

    path = Path(path)
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    static = read_static(trajectory)
    nf = trajectory.sizes["frame"]
    frames = sorted(set(range(0, nf, int(every))) | {nf - 1})
    d = float(local.attrs.get("mean_diameter", np.nan))
    x0 = np.asarray(trajectory["position"][0].values, dtype=np.float64)
    if not np.isfinite(d):
        d = float(np.median(np.hypot(*np.diff(x0, axis=0).T)))
    grid = PaintedGrid(x0, grid_spacing * d)
    rows = {}
    if series is not None:
        for name in ("stress_ratio", "volumetric_strain", "axial_strain", "void_ratio"):
            if name in series and series.sizes.get("frame") == nf:
                rows[name] = np.asarray(series[name].values, dtype=np.float64)
    if "void_ratio" not in rows and "e" in local:
        rows["void_ratio"] = np.asarray(local["e"].values)
    for name in ("e_s", "gamma_s"):
        if name in local:
            rows[name] = np.asarray(local[name].values)
    if "axial_strain" not in rows:
        rows["axial_strain"] = np.asarray(local["axial_strain"].values)
    has_bands = "band_start" in local and local.sizes.get("band", 0) > 0
    has_masks = "mask_vertices" in local
    with Recording(tmp, static, every=1, rotation_range=rotation_range,
                   recording_id=recording_id) as rec:
        boff = ragged_offsets(trajectory, "boundary_count")
        for k in frames:
            fr = read_frame(trajectory, k, boundary_offsets=boff, velocities=False, contacts=False)
            x = fr.positions
            h, v = grid.lines(x)
            views = {"grid": list(h) + list(v)}
            if k > 0:
                xp = np.asarray(trajectory["position"][k - 1].values, dtype=np.float64)
                dt = float(trajectory["time"][k] - trajectory["time"][k - 1])
                mid = 0.5 * (x + xp)
                tri = delaunay_triangles(mid).triangles
                L = _gradient_array(mid, (x - xp) / dt, tri)
                seg = max_shear_segments(mid, L, tri)
                views["max_shear"] = np.stack([seg["start"].values, seg["end"].values], axis=1)
                views["max_shear_rate"] = seg["magnitude"].values
            if has_bands:
                views["bands"] = np.stack([local["band_start"].values[k], local["band_end"].values[k]], axis=1)
                views["band_names"] = [str(b) for b in local["band"].values]
            if has_masks:
                mv = local["mask_vertices"].values[k]
                views["masks"] = [p[np.all(np.isfinite(p), axis=1)] for p in mv]
                views["mask_names"] = [str(m) for m in local["mask"].values]
            rec.log(k, fr, {name: r[k] for name, r in rows.items()}, views=views)
    tmp.replace(path)
    return {"frames": frames}


def read_recording(path) -> dict:
    """What a .rrd file holds: ``{entity_path: {"rows": int, "steps": sorted list}}``.

    Reads it back with rerun's chunk API (``rerun.chunk.RrdReader``, rerun 0.41).
    """
    from rerun.chunk import RrdReader

    out = {}
    for chunk in RrdReader(os.fspath(path)).stream().to_chunks():
        if chunk.is_static:
            continue
        entry = out.setdefault(chunk.entity_path, {"rows": 0, "steps": []})
        entry["rows"] += chunk.num_rows
        if "step" in chunk.timeline_names:
            rb = chunk.to_record_batch()
            entry["steps"].extend(int(s) for s in rb.column("step").to_pylist())
    for entry in out.values():
        entry["steps"] = sorted(entry["steps"])
    return out
