"""``trajectory.nc``: per-frame particle states and contacts, appended through netCDF4.

Layout (docs/data-model.md, "On disk"): dimensions ``frame`` (unlimited),
``particle``, ``shape``, ``vertex``, ``xy`` (2), ``contact`` (unlimited) and
``boundary_vertex`` (unlimited). The contacts and the specimen outline are CF
contiguous ragged arrays: ``contact_count(frame)`` with
``sample_dimension = "contact"`` holds how many rows of the ``contact`` variables
belong to each frame, in frame order; ``boundary_count(frame)`` likewise for the
outline polygon. Static particle data (shapes, density, initial state) are
written once when the file is created.

Every variable has ``units`` and ``long_name``; the file carries the resolved
configuration (``config``) and ``dembench_version``. The static data and the
per-particle frame variables (one chunk per frame) are zlib compressed; the
ragged arrays and the per-frame counts are not: their chunks span several frames,
and a compressed chunk is re-encoded and rewritten whole at every append, so a
crash during an append could corrupt frames already on disk (measured: a writer
killed at random times left 7 of 12 files unreadable with compressed contacts, 0
of 42 without; appends were also ~7x faster). Each frame is synced to disk after it is written, and the global
attributes ``n_frames_valid`` / ``n_contacts_valid`` / ``n_boundary_vertices_valid``
(updated last) say how much of the file is complete, so a crash loses at most
the frame being written. :meth:`TrajectoryWriter.reopen` continues a file after
a given frame: later frames and their ragged rows are overwritten in place
(the rows are located through the contact offset of that frame).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import netCDF4
import numpy as np

from ..checks import check_range
from ..frame import ATTRIBUTES, VARIABLES, Frame
from ._netcdf import (OpenFile, VALID_BOUNDARY, VALID_CONTACTS, VALID_FRAMES,
                      check_frame_index, global_attributes, write_fault)
from .readers import unreadable
from .runfolder import check_room

# netCDF name: (dims, dtype, units, long_name); dembench.frame.VARIABLES maps Frame
# attributes to these names.
STATIC_VARIABLES = {
    "shape_index": (("particle",), "i8", "1", "row of the shape table of each particle"),
    "local_vertices": (("shape", "vertex", "xy"), "f8", "m",
                       "body-frame vertices of each shape (centroid at origin, counter-clockwise, padded)"),
    "n_vertices": (("shape",), "i8", "1", "vertex count of each shape"),
    "shape_area": (("shape",), "f8", "m2", "area of each shape"),
    "density": (("particle",), "f8", "kg m-3", "particle density"),
    "initial_position": (("particle", "xy"), "f8", "m", "centroid position at the start of loading"),
    "initial_angle": (("particle",), "f8", "rad", "body rotation at the start of loading"),
}

FRAME_VARIABLES = {
    "step": (("frame",), "i8", "1", "time step number"),
    "time": (("frame",), "f8", "s", "simulated time"),
    "position": (("frame", "particle", "xy"), "f8", "m", "centroid position"),
    "angle": (("frame", "particle"), "f8", "rad", "body rotation, counter-clockwise"),
    "velocity": (("frame", "particle", "xy"), "f8", "m s-1", "centroid velocity"),
    "spin": (("frame", "particle"), "f8", "rad s-1", "angular velocity"),
}

CONTACT_VARIABLES = {
    "contact_i": (("contact",), "i8", "1", "first particle of the contact"),
    "contact_j": (("contact",), "i8", "1",
                  "second particle of the contact; -1 - w for a contact with wall w"),
    "contact_point": (("contact", "xy"), "f8", "m", "point of application (chord midpoint)"),
    "contact_normal": (("contact", "xy"), "f8", "1", "unit contact normal, from i to j"),
    "contact_force": (("contact", "xy"), "f8", "N m-1", "total force exerted by i on j, per unit thickness"),
    "contact_overlap": (("contact",), "f8", "m2", "overlap area"),
}

BOUNDARY_VARIABLES = {
    "boundary": (("boundary_vertex", "xy"), "f8", "m",
                 "specimen outline (platens and membrane), polygon vertices in order"),
}

# count variable: (the ragged dimension it counts per frame, long_name)
RAGGED_COUNTS = {
    "contact_count": ("contact", "contacts in each frame"),
    "boundary_count": ("boundary_vertex", "vertices of the specimen outline in each frame"),
}

FIELDS = ("velocities", "spins", "contacts", "boundary")

_CHUNK_ROWS = 1 << 14
_RAGGED_CHUNK_BYTES = _CHUNK_ROWS * (8 + 8 + 16 + 16 + 16 + 8 + 16)


class TrajectoryWriter(OpenFile):
    """Append frames (:class:`dembench.frame.Frame`, e.g. ``BiaxialTest.frame()``) to a trajectory file.

    Use :meth:`create` for a new file and :meth:`reopen` to continue one after a
    checkpoint. The writer is a context manager; :meth:`close` is idempotent.

    Parameters (of :meth:`create`)
    ------------------------------
    path : file to create (refused if it exists, unless ``overwrite``)
    static : dict with ``shape_index`` (N,), ``local_vertices`` (S, V, 2) m,
        ``n_vertices`` (S,), ``shape_area`` (S,) m^2, and optionally ``density``
        (N,) kg/m^3, ``initial_position`` (N, 2) m, ``initial_angle`` (N,) rad
    config : resolved configuration (YAML/JSON string or a mapping), stored as the
        ``config`` attribute
    attrs : further global attributes
    fields : which optional per-frame parts to store, a subset of
        ("velocities", "spins", "contacts", "boundary") (Frame attributes)
    complevel : zlib level 1..9 of the compressed variables (static and per-particle)
    """

    def __init__(self, ds: netCDF4.Dataset, path: Path, n_frames: int, n_contacts: int,
                 n_boundary: int):
        self._ds = ds
        self.path = path
        self.n_frames = n_frames
        self._c0 = n_contacts
        self._b0 = n_boundary
        self.n_particles = ds.dimensions["particle"].size
        self.fields = tuple(f for f in FIELDS if _field_present(ds, f))

    # ------------------------------------------------------------------ construction

    @classmethod
    def create(cls, path, static: dict, config=None, attrs=None, fields=FIELDS,
               complevel: int = 4, overwrite: bool = False) -> "TrajectoryWriter":
        path = Path(path)
        fields = tuple(fields)
        bad = [f for f in fields if f not in FIELDS]
        if bad:
            raise ValueError(f"fields: unknown {bad}; allowed {list(FIELDS)}")
        complevel = check_range("complevel", complevel, 1, 9, integer=True)
        if path.exists() and not overwrite:
            raise FileExistsError(f"{path}: exists; use TrajectoryWriter.reopen to continue it "
                                  f"or overwrite=True to replace it")
        arrays = _check_static(static)
        n = arrays["shape_index"].shape[0]
        s, v = arrays["local_vertices"].shape[:2]
        check_room(path, sum(a.nbytes for a in arrays.values()) + (1 << 20), "the file's header")
        ds = netCDF4.Dataset(path, "w", format="NETCDF4")
        try:
            global_attributes(ds, "dembench trajectory", config, attrs)
            ds.createDimension("frame", None)
            ds.createDimension("particle", n)
            ds.createDimension("shape", s)
            ds.createDimension("vertex", v)
            ds.createDimension("xy", 2)
            xy = ds.createVariable("xy", str, ("xy",))
            xy[0], xy[1] = "x", "y"
            xy.setncatts({"units": "1", "long_name": "cartesian component"})
            comp = dict(zlib=True, complevel=complevel, shuffle=True)
            for name, arr in arrays.items():
                dims, dtype, units, long_name = STATIC_VARIABLES[name]
                var = ds.createVariable(name, dtype, dims, **comp)
                var.setncatts({"units": units, "long_name": long_name})
                var[...] = arr
            for name, (dims, dtype, units, long_name) in FRAME_VARIABLES.items():
                if name in ("velocity", "spin") and ATTRIBUTES[name] not in fields:
                    continue
                if dims == ("frame",):   # step, time: plain, like the ragged counts
                    var = ds.createVariable(name, dtype, dims, chunksizes=(1024,))
                else:                    # one chunk per frame, written once
                    chunks = (1,) + tuple(ds.dimensions[d].size for d in dims[1:])
                    var = ds.createVariable(name, dtype, dims, chunksizes=chunks, **comp)
                var.setncatts({"units": units, "long_name": long_name})
            if "contacts" in fields:
                _ragged(ds, "contact_count", CONTACT_VARIABLES)
            if "boundary" in fields:
                _ragged(ds, "boundary_count", BOUNDARY_VARIABLES)
            ds.setncattr(VALID_FRAMES, 0)
            ds.setncattr(VALID_CONTACTS, 0)
            ds.setncattr(VALID_BOUNDARY, 0)
            ds.sync()
        except BaseException:
            ds.close()
            raise
        return cls(ds, path, 0, 0, 0)

    @classmethod
    def reopen(cls, path, n_frames: int) -> "TrajectoryWriter":
        """Continue ``path`` after its first ``n_frames`` frames.

        Frames from index ``n_frames`` on (e.g. those written after the
        checkpoint a run is resumed from) are overwritten by the next appends;
        they stop counting at once.
        """
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"{path}: no trajectory to continue")
        try:
            ds = netCDF4.Dataset(path, "r+")
        except (OSError, RuntimeError) as exc:
            raise unreadable(path, exc) from None
        try:
            valid = int(ds.getncattr(VALID_FRAMES))
            n_frames = check_frame_index(n_frames, valid)
            c0 = _offset(ds, "contact_count", n_frames)
            b0 = _offset(ds, "boundary_count", n_frames)
            ds.setncattr(VALID_FRAMES, n_frames)
            ds.setncattr(VALID_CONTACTS, c0)
            ds.setncattr(VALID_BOUNDARY, b0)
            ds.sync()
        except BaseException:
            ds.close()
            raise
        return cls(ds, path, n_frames, c0, b0)

    # ------------------------------------------------------------------ writing

    def append(self, frame: Frame) -> int:
        """Write one :class:`~dembench.frame.Frame` and sync the file; returns its index.

        Its ``step`` and the parts in :attr:`fields` are required; the loading's
        measures (``axial_strain``, ...) are not stored.
        """
        if self._ds is None:
            raise ValueError(f"{self.path}: writer is closed")
        if not isinstance(frame, Frame):
            raise TypeError(f"frame: expected a dembench.frame.Frame, got {type(frame).__name__}")
        ds, k, n = self._ds, self.n_frames, self.n_particles
        data = {}   # by netCDF name
        for name, (dims, dtype, *_rest) in FRAME_VARIABLES.items():
            attr = ATTRIBUTES[name]
            if dims == ("frame",):
                data[name] = _scalar(frame, attr, int if dtype == "i8" else float)
            elif name in ("position", "angle") or attr in self.fields:
                data[name] = _array(frame, attr, (n,) + ((2,) if len(dims) == 3 else ()))
        cols, b = {}, None
        if "contacts" in self.fields:
            ci = _array(frame, "contact_i", None, np.int64)
            m = ci.shape[0]
            cols = {"contact_i": ci, "contact_j": _array(frame, "contact_j", (m,), np.int64)}
            for name, (dims, *_rest) in CONTACT_VARIABLES.items():
                if name not in cols:
                    cols[name] = _array(frame, ATTRIBUTES[name],
                                        (m,) + ((2,) if len(dims) == 2 else ()))
        if "boundary" in self.fields:
            b = _array(frame, "boundary", None)
            if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 3:
                raise ValueError(f"frame.boundary: expected a polygon (M >= 3, 2), got {b.shape}")
        # Every write below may allocate a new chunk of each ragged variable.
        nbytes = sum(np.asarray(a).nbytes for a in (*data.values(), *cols.values())) \
            + _RAGGED_CHUNK_BYTES
        check_room(self.path, nbytes + (0 if b is None else b.nbytes), f"frame {k}")
        with write_fault(self.path, k):
            c1, b1 = self._c0, self._b0
            if cols:
                m = cols["contact_i"].shape[0]
                if m:
                    for name, a in cols.items():
                        ds[name][self._c0:self._c0 + m] = a
                c1 = self._c0 + m
            if b is not None:
                ds["boundary"][self._b0:self._b0 + b.shape[0]] = b
                b1 = self._b0 + b.shape[0]
            for name, a in data.items():
                ds[name][k] = a
            if "contacts" in self.fields:
                ds["contact_count"][k] = c1 - self._c0
            if "boundary" in self.fields:
                ds["boundary_count"][k] = b1 - self._b0
            # The markers go last: a crash before them leaves the previous frames valid.
            ds.setncattr(VALID_FRAMES, k + 1)
            ds.setncattr(VALID_CONTACTS, c1)
            ds.setncattr(VALID_BOUNDARY, b1)
            ds.sync()
        self.n_frames, self._c0, self._b0 = k + 1, c1, b1
        return k



# --------------------------------------------------------------------------- helpers

def _field_present(ds, field):
    if field == "contacts":
        return "contact_count" in ds.variables
    if field == "boundary":
        return "boundary_count" in ds.variables
    return VARIABLES[field] in ds.variables


def _ragged(ds, count_name, variables):
    # No compression here: these chunks are shared by consecutive frames, and a
    # compressed chunk is re-encoded and rewritten whole on every append, so a crash
    # in the middle of it would corrupt frames already synced. Uncompressed, an
    # append rewrites old bytes with identical values at most.
    dim, count_long_name = RAGGED_COUNTS[count_name]
    ds.createDimension(dim, None)
    cnt = ds.createVariable(count_name, "i8", ("frame",), chunksizes=(1024,))
    cnt.setncatts({"units": "1", "long_name": count_long_name, "sample_dimension": dim})
    for name, (dims, dtype, units, long_name) in variables.items():
        chunks = (_CHUNK_ROWS,) + ((2,) if len(dims) == 2 else ())
        var = ds.createVariable(name, dtype, dims, chunksizes=chunks)
        var.setncatts({"units": units, "long_name": long_name})


def _offset(ds, count_name, n_frames):
    if count_name not in ds.variables or n_frames == 0:
        return 0
    return int(np.sum(np.asarray(ds[count_name][:n_frames], dtype=np.int64)))


def _check_static(static):
    if not isinstance(static, dict):
        raise TypeError(f"static: expected a dict, got {type(static).__name__}")
    for key in ("shape_index", "local_vertices", "n_vertices", "shape_area"):
        if key not in static:
            raise ValueError(f"static[{key!r}]: required (see docs/data-model.md)")
    unknown = sorted(set(static) - set(STATIC_VARIABLES))
    if unknown:
        warnings.warn(f"static: keys {unknown} are not part of the trajectory layout and are "
                      f"not stored", stacklevel=3)
    out = {}
    si = np.asarray(static["shape_index"], dtype=np.int64)
    lv = np.asarray(static["local_vertices"], dtype=np.float64)
    if si.ndim != 1 or si.size < 1:
        raise ValueError(f"static['shape_index']: expected shape (N,), got {si.shape}")
    if lv.ndim != 3 or lv.shape[2] != 2:
        raise ValueError(f"static['local_vertices']: expected shape (S, V, 2), got {lv.shape}")
    n, s = si.shape[0], lv.shape[0]
    if si.min() < 0 or si.max() >= s:
        raise ValueError(f"static['shape_index']: values must be in 0..{s - 1}")
    shapes = {"shape_index": (n,), "local_vertices": lv.shape, "n_vertices": (s,),
              "shape_area": (s,), "density": (n,), "initial_position": (n, 2),
              "initial_angle": (n,)}
    for key, shape in shapes.items():
        if key not in static or static[key] is None:
            continue
        dtype = np.int64 if STATIC_VARIABLES[key][1] == "i8" else np.float64
        a = np.asarray(static[key], dtype=dtype)
        if key == "density" and a.ndim == 0:
            a = np.full(n, float(a))
        if a.shape != shape:
            raise ValueError(f"static[{key!r}]: expected shape {shape}, got {a.shape}")
        if dtype is np.float64 and not np.all(np.isfinite(a)):
            raise ValueError(f"static[{key!r}]: values must be finite")
        out[key] = a
    return out


def _scalar(frame, attr, kind):
    v = getattr(frame, attr)
    if v is None:
        raise ValueError(f"frame.{attr}: missing (a stored frame needs it)")
    return kind(np.asarray(v).item())


def _array(frame, attr, shape, dtype=np.float64):
    v = getattr(frame, attr)
    if v is None:
        raise ValueError(f"frame.{attr}: missing (the writer was created with this field)")
    a = np.asarray(v, dtype=dtype)
    if shape is not None and a.shape != shape:
        raise ValueError(f"frame.{attr}: expected shape {shape}, got {a.shape}")
    if shape is None and dtype is np.int64 and a.ndim != 1:
        raise ValueError(f"frame.{attr}: expected shape (C,), got {a.shape}")
    return a


def sizes(path) -> dict:
    """Valid frame / contact / outline row counts of a trajectory file (cheap)."""
    try:
        with netCDF4.Dataset(os.fspath(path), "r") as ds:
            return {"frame": int(ds.getncattr(VALID_FRAMES)),
                    "contact": int(ds.getncattr(VALID_CONTACTS)),
                    "boundary_vertex": int(ds.getncattr(VALID_BOUNDARY))}
    except (OSError, RuntimeError, AttributeError) as exc:
        raise unreadable(path, exc) from None
