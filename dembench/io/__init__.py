"""On-disk data of runs: trajectories and series (netCDF4, CF-style), read back as xarray.

trajectory  TrajectoryWriter: per-frame particle states, ragged contacts and outline
series      SeriesWriter: one row of named scalars per frame (``global.nc``)
readers     open_trajectory / open_series (xarray), read_frame, frame_contacts, read_static

Appends go straight to the file and are synced frame by frame; whole-file
writes (:func:`write_text_atomic`) go through a temporary name and a rename.
See docs/data-model.md for the layout.
"""

from ._netcdf import config_text, write_json_atomic, write_text_atomic
from .readers import (frame_boundary, frame_contacts, frames_through_step, open_series,
                      open_trajectory, ragged_offsets, read_frame, read_static)
from .series import SeriesWriter
from .trajectory import TrajectoryWriter, sizes

__all__ = ["TrajectoryWriter", "SeriesWriter", "open_trajectory", "open_series", "read_frame",
           "read_static", "frame_contacts", "frame_boundary", "frames_through_step",
           "ragged_offsets", "sizes", "config_text", "write_text_atomic", "write_json_atomic"]
