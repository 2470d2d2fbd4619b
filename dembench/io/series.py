"""``global.nc``: one row per frame of named scalars (global measures) with units.

The variables are declared once, from a units table ``{name: (units, long_name)}``
(e.g. :data:`dembench.measure.global_measures.UNITS`), along the unlimited
``frame`` dimension. ``step`` (int) and ``time`` (s) are always present. Rows are
synced one by one (uncompressed, so that an append never rewrites synced rows); ``n_frames_valid`` marks the complete ones, as in
:mod:`dembench.io.trajectory`, and :meth:`SeriesWriter.reopen` continues after
a given row.
"""

from __future__ import annotations

import math
from pathlib import Path

import netCDF4
import numpy as np

from ._netcdf import OpenFile, VALID_FRAMES, check_frame_index, global_attributes, write_fault
from .readers import unreadable
from .runfolder import check_room

_FIXED = {"step": ("1", "time step number"), "time": ("s", "simulated time")}


class SeriesWriter(OpenFile):
    """Append rows of named scalars to a netCDF file.

    Use :meth:`create` (with the units table) or :meth:`reopen`. A row is a
    mapping name -> number; names not in the table are refused, names missing
    from a row are stored as NaN (the measure was not available).
    """

    def __init__(self, ds, path, n_frames):
        self._ds = ds
        self.path = Path(path)
        self.n_frames = n_frames
        self.names = [v for v in ds.variables if ds[v].dimensions == ("frame",)]

    @classmethod
    def create(cls, path, units: dict, config=None, attrs=None,
               overwrite: bool = False) -> "SeriesWriter":
        path = Path(path)
        if path.exists() and not overwrite:
            raise FileExistsError(f"{path}: exists; use SeriesWriter.reopen to continue it "
                                  f"or overwrite=True to replace it")
        table = dict(_FIXED)
        for name, spec in units.items():
            if name in _FIXED:
                continue
            if not (isinstance(spec, (tuple, list)) and len(spec) == 2):
                raise ValueError(f"units[{name!r}]: expected (units, long_name), got {spec!r}")
            table[name] = (str(spec[0]), str(spec[1]))
        check_room(path, 1 << 20, "the file's header")
        ds = netCDF4.Dataset(path, "w", format="NETCDF4")
        try:
            global_attributes(ds, "dembench global measures", config, attrs)
            ds.createDimension("frame", None)
            for name, (u, long_name) in table.items():
                dtype = "i8" if name == "step" else "f8"
                # Uncompressed: a compressed chunk holds many rows and is rewritten
                # whole on every append, so a crash then could corrupt synced rows.
                var = ds.createVariable(name, dtype, ("frame",), chunksizes=(1024,))
                var.setncatts({"units": u, "long_name": long_name})
            ds.setncattr(VALID_FRAMES, 0)
            ds.sync()
        except BaseException:
            ds.close()
            raise
        return cls(ds, path, 0)

    @classmethod
    def reopen(cls, path, n_frames: int) -> "SeriesWriter":
        """Continue ``path`` after its first ``n_frames`` rows (later rows are overwritten)."""
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"{path}: no series to continue")
        try:
            ds = netCDF4.Dataset(path, "r+")
        except (OSError, RuntimeError) as exc:
            raise unreadable(path, exc) from None
        try:
            n_frames = check_frame_index(n_frames, int(ds.getncattr(VALID_FRAMES)))
            ds.setncattr(VALID_FRAMES, n_frames)
            ds.sync()
        except BaseException:
            ds.close()
            raise
        return cls(ds, path, n_frames)

    def append(self, row: dict) -> int:
        """Write one row and sync; returns its index."""
        if self._ds is None:
            raise ValueError(f"{self.path}: writer is closed")
        unknown = sorted(set(row) - set(self.names))
        if unknown:
            raise KeyError(f"row: names {unknown} are not in the series table "
                           f"(declare them in the units table at create)")
        if "step" not in row:
            raise KeyError("row['step']: missing")
        k = self.n_frames
        values = {}
        for name in self.names:
            v = row.get(name, math.nan)
            values[name] = int(v) if name == "step" else \
                (float(np.asarray(v).item()) if v is not None else math.nan)
        # a row may start a new chunk (1024 rows) of every variable
        check_room(self.path, 8 * 1024 * len(self.names), f"frame {k}")
        with write_fault(self.path, k):
            for name, v in values.items():
                self._ds[name][k] = v
            self._ds.setncattr(VALID_FRAMES, k + 1)
            self._ds.sync()
        self.n_frames = k + 1
        return k
