"""What the appending writers share: file attributes, the valid-length marker, atomic writes.

Crash safety
------------
A netCDF file cannot shrink its unlimited dimensions, and a run may die in the
middle of writing a frame. Every appending file therefore carries two global
attributes that are updated *last*, after a frame's data, and then synced:

``n_frames_valid``
    frames that are complete; rows of ``frame`` beyond it are stale (from a
    crash or from before a resume) and are ignored by the readers.
``n_contacts_valid`` (trajectories only)
    rows of the ragged ``contact`` dimension that belong to the valid frames.

Appends go straight to the file (no temporary copy); whole-file writes (the
resolved configuration, figures) go to a temporary name and are renamed.
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path

import numpy as np

from .. import __version__

VALID_FRAMES = "n_frames_valid"
VALID_CONTACTS = "n_contacts_valid"
VALID_BOUNDARY = "n_boundary_vertices_valid"
CONVENTIONS = "CF-1.8"


def config_text(config) -> str:
    """The resolved configuration as text: a string is kept, a mapping becomes JSON."""
    if config is None:
        return ""
    if isinstance(config, str):
        return config
    return json.dumps(config, indent=1, sort_keys=True, default=_json_default)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, os.PathLike):
        return os.fspath(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def global_attributes(ds, title: str, config=None, attrs=None):
    """Set the attributes every dembench file carries (CF conventions, version, config)."""
    ds.setncattr("Conventions", CONVENTIONS)
    ds.setncattr("title", title)
    ds.setncattr("dembench_version", __version__)
    ds.setncattr("config", config_text(config))
    for k, v in (attrs or {}).items():
        ds.setncattr(k, _attr_value(k, v))


def _attr_value(name, v):
    if isinstance(v, (bool, np.bool_)):
        return int(v)
    if isinstance(v, (int, float, str, np.integer, np.floating)):
        return v
    if isinstance(v, (list, tuple, np.ndarray)):
        return np.asarray(v)
    if isinstance(v, dict):
        return json.dumps(v, sort_keys=True, default=_json_default)
    raise TypeError(f"attrs[{name!r}]: unsupported attribute type {type(v).__name__}")


def write_text_atomic(path, text: str) -> Path:
    """Write a whole text file through a temporary name and an atomic rename."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path


def write_json_atomic(path, obj) -> Path:
    return write_text_atomic(path, json.dumps(obj, indent=1, sort_keys=True,
                                              default=_json_default) + "\n")


@contextlib.contextmanager
def write_fault(path, k: int):
    """Turn a netCDF/HDF5 failure while writing frame ``k`` into a RunFileError naming the file."""
    from .runfolder import RunFileError, is_disk_full

    try:
        yield
    except (RuntimeError, OSError) as exc:
        cause = "the disk is full" if is_disk_full(exc) else f"{type(exc).__name__}: {exc}"
        raise RunFileError(path, f"writing frame {k} failed ({cause}); an HDF5 file whose write "
                                 f"fails half way is usually unreadable afterwards",
                           "Free space if the disk is full") from exc


def check_frame_index(n_frames: int, n_valid: int, name: str = "n_frames") -> int:
    n_frames = int(n_frames)
    if not 0 <= n_frames <= n_valid:
        raise ValueError(f"{name} = {n_frames}: allowed range 0..{n_valid} "
                         f"(the file holds {n_valid} complete frames)")
    return n_frames


class OpenFile:
    """The lifecycle both appending writers share: an open netCDF4 Dataset in ``_ds``."""

    _ds = None

    def flush(self):
        if self._ds is not None:
            self._ds.sync()

    def close(self):
        if self._ds is not None:
            self._ds.close()
            self._ds = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
