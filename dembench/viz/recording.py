"""Rerun recordings (``run.rrd``) of a biaxial test, written straight to a file.

Entities (all on the ``step`` sequence timeline, plus ``sim_time``):

``specimen/particles``
    every particle as a closed line strip (one LineStrips2D per logged frame),
    coloured by its rotation since the start of shearing through a diverging
    colour map fixed to +-``rotation_range`` (so colours compare across frames);
``specimen/boundary``
    the specimen outline (platens and membrane), closed;
``series/stress_ratio``, ``series/volumetric_strain``, ``series/axial_strain``
    Scalars, one value per logged frame.

Only every ``every``-th frame is logged. A recording cannot be appended to after
its writer has closed; a resumed run writes it anew by replaying the stored
frames (``dembench.io.read_frame``) before continuing.
"""

from __future__ import annotations

import os

import numpy as np

from ..geometry import world_vertices

SERIES = {"stress_ratio": "stress ratio sigma1 / sigma3",
          "volumetric_strain": "volumetric strain (compression positive)",
          "axial_strain": "axial strain (compression positive)"}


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
                           for n in SERIES])))
        self._rec.send_blueprint(bp)

    def log(self, frame_index: int, frame: dict, measures: dict | None = None) -> bool:
        """Log ``frame`` (a frame dict) if ``frame_index`` is a multiple of ``every``.

        ``measures`` supplies the series (``stress_ratio``, ``volumetric_strain``,
        ``axial_strain``); frame keys of the same names are used when it lacks them.
        Returns whether the frame was logged.
        """
        if self._rec is None:
            raise ValueError(f"{self.path}: recording is closed")
        if int(frame_index) % self.every:
            return False
        rr, rec = self._rr, self._rec
        rec.set_time("step", sequence=int(frame["step"]))
        rec.set_time("sim_time", duration=float(frame["time"]))
        angle = np.asarray(frame["angle"], dtype=np.float64)
        rot = angle - (self._ref if self._ref is not None else angle)
        strips = closed_strips(self._lv, self._nv, self._si, frame["position"], angle)
        rec.log("specimen/particles",
                rr.LineStrips2D(strips, colors=rotation_colors(rot, self.rotation_range),
                                radii=rr.Radius.ui_points(1.0)))
        if frame.get("boundary") is not None:
            b = np.asarray(frame["boundary"], dtype=np.float32)
            rec.log("specimen/boundary",
                    rr.LineStrips2D([np.vstack([b, b[:1]])], colors=[(20, 20, 20)],
                                    radii=rr.Radius.ui_points(2.0)))
        measures = measures or {}
        for name in SERIES:
            v = measures.get(name, frame.get(name))
            if v is not None and np.isfinite(v):
                rec.log(f"series/{name}", rr.Scalars(float(v)))
        self.n_logged += 1
        return True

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
