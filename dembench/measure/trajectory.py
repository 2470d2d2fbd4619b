"""Particle shapes of trajectory Datasets, and frames assembled into one (docs/data-model.md).

Frames themselves are :class:`dembench.frame.Frame`, read with :func:`dembench.io.read_frame`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from ..frame import VARIABLES, Frame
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
    the outline are included when every frame has them.
    """
    frames = list(frames)
    if not frames:
        raise MeasureError("frames: at least one frame is needed")

    def have(attr):
        return all(getattr(f, attr) is not None for f in frames)

    def concat(attr):
        return np.concatenate([getattr(f, attr) for f in frames])

    particle = (("positions", ("frame", "particle", "xy"), "m", "centroid position"),
                ("angles", ("frame", "particle"), "rad", "body rotation"),
                ("velocities", ("frame", "particle", "xy"), "m/s", "centroid velocity"),
                ("spins", ("frame", "particle"), "rad/s", "angular velocity"))
    data = {"time": (("frame",), np.array([f.time for f in frames]), {"units": "s", "long_name": "time"})}
    for attr, dims, units, long_name in particle[:2]:
        data[VARIABLES[attr]] = (dims, np.stack([getattr(f, attr) for f in frames]),
                                 {"units": units, "long_name": long_name})
    data.update({
        "shape_index": (("particle",), shapes.shape_index, {"units": "1", "long_name": "shape of each particle"}),
        "local_vertices": (("shape", "vertex", "xy"), shapes.local_vertices,
                           {"units": "m", "long_name": "body-frame vertices"}),
        "n_vertices": (("shape",), shapes.n_vertices, {"units": "1", "long_name": "vertex count"}),
        "shape_area": (("shape",), shapes.shape_area, {"units": "m^2", "long_name": "shape area"}),
    })
    if have("step"):
        data["step"] = (("frame",), np.array([f.step for f in frames], dtype=np.int64),
                        {"units": "1", "long_name": "time step number"})
    for attr, dims, units, long_name in particle[2:]:
        if have(attr):
            data[VARIABLES[attr]] = (dims, np.stack([getattr(f, attr) for f in frames]),
                                     {"units": units, "long_name": long_name})
    if all(f.has_contacts for f in frames):
        data["contact_count"] = (("frame",), np.array([f.contact_i.shape[0] for f in frames]),
                                 {"units": "1", "long_name": "contacts per frame",
                                  "sample_dimension": "contact"})
        for attr, dims, units in (("contact_i", ("contact",), "1"), ("contact_j", ("contact",), "1"),
                                  ("contact_point", ("contact", "xy"), "m"),
                                  ("contact_force", ("contact", "xy"), "N/m"),
                                  ("contact_normal", ("contact", "xy"), "1"),
                                  ("contact_overlap", ("contact",), "m^2")):
            if have(attr):
                data[VARIABLES[attr]] = (dims, concat(attr), {"units": units})
    if have("boundary"):
        data["boundary_count"] = (("frame",), np.array([len(f.boundary) for f in frames]),
                                  {"units": "1", "long_name": "outline vertices per frame",
                                   "sample_dimension": "boundary_vertex"})
        data[VARIABLES["boundary"]] = (("boundary_vertex", "xy"), concat("boundary"),
                                       {"units": "m", "long_name": "specimen outline"})
    return xr.Dataset({k: xr.Variable(*v) for k, v in data.items()},
                      coords={"xy": ["x", "y"]}, attrs=dict(attrs or {}))
