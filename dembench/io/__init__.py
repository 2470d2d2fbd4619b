"""On-disk data of runs: trajectories and series (netCDF4, CF-style), read back as xarray.

trajectory  TrajectoryWriter: per-frame particle states, ragged contacts and outline
series      SeriesWriter: one row of named scalars per frame (``global.nc``)
readers     open_trajectory / open_series (xarray), read_frame / iter_frames (Frame), read_static
checkpoint  a run's checkpoints: written beside the previous one, checked before trusted
runfolder   the run-folder lock, file faults (RunFileError), room on the disk, config digests
combine     an experiment's members merged into one dataset (combined.nc), open_experiment

Appends go straight to the file and are synced frame by frame; whole-file
writes (:func:`write_text_atomic`) go through a temporary name and a rename.
See docs/data-model.md for the layout.
"""

from ._netcdf import config_text, write_json_atomic, write_text_atomic
from .readers import (frame_steps, frames_through_step, iter_frames, open_series, open_trajectory,
                      ragged_offsets, read_frame, read_static)
from .runfolder import (DiskFullError, RunFileError, RunFolderBusy, RunLock, check_room,
                        config_differences, config_digest)
from .series import SeriesWriter
from .trajectory import TrajectoryWriter, sizes
from .combine import combine, combine_experiment, open_experiment  # noqa: E402

__all__ = ["TrajectoryWriter", "SeriesWriter", "open_trajectory", "open_series", "read_frame",
           "read_static", "iter_frames", "frames_through_step",
           "frame_steps", "ragged_offsets", "sizes", "config_text", "write_text_atomic",
           "write_json_atomic", "RunLock", "RunFileError", "RunFolderBusy", "DiskFullError",
           "check_room", "config_digest", "config_differences", "combine",
           "combine_experiment", "open_experiment"]
