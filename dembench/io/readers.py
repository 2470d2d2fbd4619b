"""Readers: trajectory and series files as xarray Datasets, frames as plain arrays.

The Datasets are opened lazily and cut to the complete part of the file (the
``n_frames_valid`` / ``n_contacts_valid`` markers), so rows left by a crash or
by a resume are never seen. Close them (or use ``with``) when done.
"""

from __future__ import annotations

import os

import netCDF4
import numpy as np
import xarray as xr

from ._netcdf import VALID_BOUNDARY, VALID_CONTACTS, VALID_FRAMES
from .runfolder import RunFileError

CONTACT_KEYS = ("contact_i", "contact_j", "contact_point", "contact_normal", "contact_force",
                "contact_overlap")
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

    Dimensions are cut to the valid frames and ragged rows. Frame ``k``'s contacts:
    :func:`frame_contacts`; the whole frame as a dict: :func:`read_frame`.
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


def ragged_offsets(ds: xr.Dataset, count: str = "contact_count") -> np.ndarray:
    """Start of each frame's rows in a ragged dimension, (F + 1,) int64."""
    cnt = np.asarray(ds[count].values, dtype=np.int64)
    off = np.zeros(cnt.shape[0] + 1, dtype=np.int64)
    np.cumsum(cnt, out=off[1:])
    return off


def _frame_index(ds, k):
    nf = ds.sizes["frame"]
    k = int(k)
    if not -nf <= k < nf:
        raise IndexError(f"frame {k}: outside [0, {nf - 1}] ({nf} frames)")
    return k % nf


def frame_contacts(ds: xr.Dataset, k: int, offsets=None) -> dict:
    """Contacts of frame ``k`` as a dict of numpy arrays (keys of docs/data-model.md)."""
    if "contact_count" not in ds.variables:
        raise KeyError("contact_count: this trajectory holds no contacts")
    k = _frame_index(ds, k)
    off = ragged_offsets(ds) if offsets is None else offsets
    rows = slice(int(off[k]), int(off[k + 1]))
    return {name: np.asarray(ds[name][rows].values) for name in CONTACT_KEYS
            if name in ds.variables}


def frame_boundary(ds: xr.Dataset, k: int, offsets=None) -> np.ndarray:
    """Specimen outline (M, 2) of frame ``k``, m."""
    k = _frame_index(ds, k)
    off = ragged_offsets(ds, "boundary_count") if offsets is None else offsets
    return np.asarray(ds["boundary"][int(off[k]):int(off[k + 1])].values)


def read_frame(ds: xr.Dataset, k: int) -> dict:
    """Frame ``k`` as the dict ``BiaxialTest.frame()`` gives (the stored parts of it)."""
    k = _frame_index(ds, k)
    out = {"step": int(ds["step"][k]), "time": float(ds["time"][k])}
    for name in ("position", "angle", "velocity", "spin"):
        if name in ds.variables:
            out[name] = np.asarray(ds[name][k].values)
    if "contact_count" in ds.variables:
        out.update(frame_contacts(ds, k))
    if "boundary_count" in ds.variables:
        out["boundary"] = frame_boundary(ds, k)
    return out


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
