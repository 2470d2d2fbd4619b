"""Readers: trajectory and series files as xarray Datasets, frames as :class:`dembench.frame.Frame`.

The Datasets are opened lazily and cut to the complete part of the file (the
``n_frames_valid`` / ``n_contacts_valid`` markers), so rows left by a crash or
by a resume are never seen. Close them (or use ``with``) when done.
"""

from __future__ import annotations

import os

import netCDF4
import numpy as np
import xarray as xr

from ..frame import CONTACT_ATTRIBUTES, VARIABLES, Frame
from ._netcdf import VALID_BOUNDARY, VALID_CONTACTS, VALID_FRAMES
from .runfolder import RunFileError

STATIC_KEYS = ("shape_index", "local_vertices", "n_vertices", "shape_area", "density",
               "initial_position", "initial_angle")


def _open(path) -> xr.Dataset:
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"{path}: no such file")
    try:
        return xr.open_dataset(path, engine="netcdf4", decode_timedelta=False,
                               decode_times=False, mask_and_scale=False)
    except (OSError, RuntimeError, ValueError) as exc:
        raise unreadable(path, exc) from None


def unreadable(path, exc) -> RunFileError:
    """The fault of a netCDF file that cannot be opened."""
    return RunFileError(path, f"cannot be read ({type(exc).__name__}: {exc}): it is damaged or "
                              f"truncated (a write that failed half way, a copy cut short)",
                        "Restore it from a copy; a run's files are recomputed by running it "
                        "anew (overwrite=true)")


def open_trajectory(path) -> xr.Dataset:
    """A trajectory file (see :mod:`dembench.io.trajectory`) as a lazy xarray Dataset.

    Dimensions are cut to the valid frames and ragged rows. Frame ``k`` as a
    :class:`dembench.frame.Frame`: :func:`read_frame`.
    """
    ds = _open(path)
    cut = {"frame": int(ds.attrs.get(VALID_FRAMES, ds.sizes.get("frame", 0)))}
    if "contact" in ds.dims:
        cut["contact"] = int(ds.attrs.get(VALID_CONTACTS, ds.sizes["contact"]))
    if "boundary_vertex" in ds.dims:
        cut["boundary_vertex"] = int(ds.attrs.get(VALID_BOUNDARY, ds.sizes["boundary_vertex"]))
    return ds.isel({d: slice(0, n) for d, n in cut.items()})


def open_series(path) -> xr.Dataset:
    """A ``global.nc`` series file as an xarray Dataset cut to its complete rows."""
    ds = _open(path)
    return ds.isel(frame=slice(0, int(ds.attrs.get(VALID_FRAMES, ds.sizes.get("frame", 0)))))


def ragged_offsets(ds: xr.Dataset, count: str = "contact_count") -> np.ndarray | None:
    """Start of each frame's rows in a ragged dimension from its per-frame ``count``,
    (F + 1,) int64; None when the file has no ``count``."""
    if count not in ds.variables:
        return None
    cnt = np.asarray(ds[count].values, dtype=np.int64)
    off = np.zeros(cnt.shape[0] + 1, dtype=np.int64)
    np.cumsum(cnt, out=off[1:])
    return off


def _frame_index(ds, k):
    nf = ds.sizes.get("frame", 0)
    k = int(k)
    if not -nf <= k < nf:
        raise IndexError(f"frame {k}: outside [0, {nf - 1}] ({nf} frames)")
    return k % nf


def read_frame(ds: xr.Dataset, k: int, offsets=None, boundary_offsets=None,
               velocities: bool = True, contacts: bool = True) -> Frame:
    """Frame ``k`` (a position along ``frame``, negative from the end) of a trajectory.

    Parameters
    ----------
    ds : trajectory Dataset (:func:`open_trajectory`, or the layout of
        docs/data-model.md built in memory)
    k : frame position
    offsets, boundary_offsets : (F + 1,) int64, optional
        :func:`ragged_offsets` of the contacts and of the outline; pass them when
        reading many frames, else they are computed from the counts at every call.
    velocities : read ``velocities`` and ``spins`` (when stored)
    contacts : read the contacts (when stored)

    Returns
    -------
    Frame with the stored parts (float64; contact ids int64); the rest None.
    Only frame ``k``'s rows are read from a lazily opened file.
    """
    k = _frame_index(ds, k)
    parts = ("positions", "angles") + (("velocities", "spins") if velocities else ())
    arrays = {a: np.asarray(ds[VARIABLES[a]][k].values, dtype=np.float64) for a in parts
              if VARIABLES[a] in ds.variables}
    step = int(ds[VARIABLES["step"]][k]) if VARIABLES["step"] in ds.variables else None
    fr = Frame(step=step, time=float(ds[VARIABLES["time"]][k]), **arrays)
    if contacts and "contact_count" in ds.variables:
        off = ragged_offsets(ds) if offsets is None else offsets
        rows = slice(int(off[k]), int(off[k + 1]))
        for attr in CONTACT_ATTRIBUTES:
            name = VARIABLES[attr]
            if name in ds.variables:
                # index before .values: a lazily opened file then reads only these rows
                dtype = np.int64 if attr in ("contact_i", "contact_j") else np.float64
                setattr(fr, attr, np.asarray(ds[name][rows].values, dtype=dtype))
    if "boundary_count" in ds.variables:
        off = ragged_offsets(ds, "boundary_count") if boundary_offsets is None else boundary_offsets
        fr.boundary = np.asarray(ds["boundary"][int(off[k]):int(off[k + 1])].values,
                                 dtype=np.float64)
    return fr


def iter_frames(ds: xr.Dataset, frames=None, velocities: bool = True, contacts: bool = True):
    """Yield :func:`read_frame` of the given frame positions (default all), in order."""
    off = ragged_offsets(ds)
    boff = ragged_offsets(ds, "boundary_count")
    for k in range(ds.sizes["frame"]) if frames is None else frames:
        yield read_frame(ds, int(k), off, boff, velocities, contacts)


def read_static(ds: xr.Dataset) -> dict:
    """The static particle data, as the dict ``BiaxialTest.static()`` gives."""
    return {name: np.asarray(ds[name].values) for name in STATIC_KEYS if name in ds.variables}


def frames_through_step(path, step: int) -> int:
    """Number of leading complete frames of a trajectory or series file with ``step <= step``.

    This is the frame count to keep when resuming from a checkpoint taken at ``step``.
    """
    return int(np.searchsorted(frame_steps(path), int(step), side="right"))


def frame_steps(path) -> np.ndarray:
    """Steps (F,) int64 of the complete frames of a trajectory or series file."""
    try:
        with netCDF4.Dataset(os.fspath(path), "r") as ds:
            n = int(ds.getncattr(VALID_FRAMES))
            return np.asarray(ds["step"][:n], dtype=np.int64)
    except (OSError, RuntimeError, KeyError, AttributeError) as exc:
        raise unreadable(path, exc) from None
