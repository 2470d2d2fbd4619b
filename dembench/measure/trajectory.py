"""Particle shapes of trajectory Datasets, and frames assembled into one (docs/data-model.md).

Frames themselves are :class:`dembench.frame.Frame`, read with :func:`dembench.io.read_frame`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from ..frame import ATTRIBUTES, VARIABLES, Frame
from ..geometry import signed_area
from ._common import MeasureError


@dataclass
class Shapes:
    """Particle shapes: ``shape_index`` (N,), ``local_vertices`` (S, V, 2) m,
    ``n_vertices`` (S,), ``shape_area`` (S,) m^2."""

    shape_index: np.ndarray
    local_vertices: np.ndarray
    n_vertices: np.ndarray
    shape_area: np.ndarray

    @classmethod
    def from_table(cls, table, shape_index) -> "Shapes":
        """From a :class:`dembench.geometry.ShapeTable` and per-particle shape ids."""
        return cls(np.asarray(shape_index, dtype=np.int64), table.local_vertices,
                   table.n_vertices, table.area)

    @property
    def particle_area(self) -> np.ndarray:
        return self.shape_area[self.shape_index]

    @property
    def mean_diameter(self) -> float:
        """Mean equivalent diameter sqrt(4 A / pi) of the particles, m."""
        return float(np.mean(np.sqrt(4.0 * self.particle_area / np.pi)))


_REQUIRED = ("time", "position", "angle", "shape_index", "local_vertices", "n_vertices")


def shapes_from_dataset(ds: xr.Dataset) -> Shapes:
    missing = [v for v in _REQUIRED if v not in ds.variables]
    if missing:
        raise MeasureError(f"trajectory: missing variables {missing} (see docs/data-model.md)")
    lv = np.asarray(ds["local_vertices"].values, dtype=np.float64)
    nv = np.asarray(ds["n_vertices"].values, dtype=np.int64)
    if "shape_area" in ds.variables:
        area = np.asarray(ds["shape_area"].values, dtype=np.float64)
    else:
        area = np.array([abs(signed_area(lv[s, :nv[s]])) for s in range(lv.shape[0])])
    return Shapes(np.asarray(ds["shape_index"].values, dtype=np.int64), lv, nv, area)


def make_trajectory(shapes: Shapes, frames: list[Frame], attrs=None) -> xr.Dataset:
    """Assemble frames into a Dataset with the on-disk layout of docs/data-model.md.

    Useful for synthetic data and tests; ``step``, velocities, spins, contacts and
    the outline are included when every frame has them. Dimensions, units and long
    names are the trajectory writer's (``dembench.io.trajectory``).
    """
    from ..io.trajectory import (BOUNDARY_VARIABLES, CONTACT_VARIABLES, FRAME_VARIABLES,
                                 RAGGED_COUNTS, STATIC_VARIABLES)

    frames = list(frames)
    if not frames:
        raise MeasureError("frames: at least one frame is needed")

    def have(attr):
        return all(getattr(f, attr) is not None for f in frames)

    def variable(table, name, values):
        dims, _, units, long_name = table[name]
        return dims, values, {"units": units, "long_name": long_name}

    def count(name, values):
        dim, long_name = RAGGED_COUNTS[name]
        return ("frame",), np.array(values, dtype=np.int64), {
            "units": "1", "long_name": long_name, "sample_dimension": dim}

    data = {"time": variable(FRAME_VARIABLES, "time", np.array([f.time for f in frames]))}
    if have("step"):
        data["step"] = variable(FRAME_VARIABLES, "step", np.array([f.step for f in frames], dtype=np.int64))
    for attr in ("positions", "angles", "velocities", "spins"):
        if attr in ("positions", "angles") or have(attr):
            name = VARIABLES[attr]
            data[name] = variable(FRAME_VARIABLES, name, np.stack([getattr(f, attr) for f in frames]))
    for name, values in (("shape_index", shapes.shape_index), ("local_vertices", shapes.local_vertices),
                         ("n_vertices", shapes.n_vertices), ("shape_area", shapes.shape_area)):
        data[name] = variable(STATIC_VARIABLES, name, values)
    if all(f.has_contacts for f in frames):
        data["contact_count"] = count("contact_count", [f.contact_i.shape[0] for f in frames])
        for name in CONTACT_VARIABLES:
            attr = ATTRIBUTES[name]
            if have(attr):
                data[name] = variable(CONTACT_VARIABLES, name,
                                      np.concatenate([getattr(f, attr) for f in frames]))
    if have("boundary"):
        data["boundary_count"] = count("boundary_count", [len(f.boundary) for f in frames])
        data["boundary"] = variable(BOUNDARY_VARIABLES, "boundary",
                                    np.concatenate([f.boundary for f in frames]))
    return xr.Dataset({k: xr.Variable(*v) for k, v in data.items()},
                      coords={"xy": ["x", "y"]}, attrs=dict(attrs or {}))
