"""Thin access to trajectory Datasets (docs/data-model.md) as plain arrays per frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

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


@dataclass
class Frame:
    """One stored state. Arrays follow docs/data-model.md; optional parts may be None."""

    time: float
    positions: np.ndarray
    angles: np.ndarray
    velocities: np.ndarray | None = None
    spins: np.ndarray | None = None
    contact_i: np.ndarray | None = None
    contact_j: np.ndarray | None = None
    contact_point: np.ndarray | None = None
    contact_force: np.ndarray | None = None
    contact_normal: np.ndarray | None = None
    contact_overlap: np.ndarray | None = None   # (C,) overlap areas, m^2
    boundary: np.ndarray | None = None     # (M, 2) specimen outline, m

    def overlap_pairs(self):
        """(i, j, area) of the particle-particle contacts with their overlap areas, or None."""
        if self.contact_overlap is None or self.contact_i is None:
            return None
        pp = self.contact_j >= 0
        return self.contact_i[pp], self.contact_j[pp], self.contact_overlap[pp]

    @property
    def has_contacts(self) -> bool:
        return self.contact_i is not None and self.contact_j is not None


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


def _ragged_offsets(ds: xr.Dataset, count: str) -> np.ndarray | None:
    """Start of each frame's rows of a ragged dimension from its per-frame ``count``, (F + 1,)."""
    if count not in ds.variables:
        return None
    cnt = np.asarray(ds[count].values, dtype=np.int64)
    off = np.zeros(cnt.shape[0] + 1, dtype=np.int64)
    np.cumsum(cnt, out=off[1:])
    return off


def contact_offsets(ds: xr.Dataset) -> np.ndarray | None:
    """Start of each frame's rows in the ragged ``contact`` dimension, (F + 1,)."""
    return _ragged_offsets(ds, "contact_count")


def boundary_offsets(ds: xr.Dataset) -> np.ndarray | None:
    """Start of each frame's outline vertices in the ragged ``boundary_vertex`` dimension, (F + 1,)."""
    return _ragged_offsets(ds, "boundary_count")


def frame_from_dataset(ds: xr.Dataset, k: int, offsets=None, boundary_offsets_=None,
                       velocities: bool = True) -> Frame:
    """Arrays of frame ``k`` (an integer position along ``frame``).

    ``offsets`` / ``boundary_offsets_``: the ragged offsets of the contacts and
    the outline (:func:`contact_offsets`, :func:`boundary_offsets`), computed
    when not given. ``velocities=False`` skips reading velocities and spins.
    """
    nf = ds.sizes.get("frame", 0)
    if not -nf <= k < nf:
        raise MeasureError(f"frame: {k} is outside [0, {nf - 1}]")
    sel = ds.isel(frame=k)

    def get(name):
        return np.asarray(sel[name].values, dtype=np.float64) if name in ds.variables else None

    fr = Frame(time=float(sel["time"].values), positions=get("position"), angles=get("angle"),
               velocities=get("velocity") if velocities else None,
               spins=get("spin") if velocities else None)
    if offsets is None:
        offsets = contact_offsets(ds)
    if offsets is not None and "contact_i" in ds.variables:
        kk = k % nf
        rows = slice(int(offsets[kk]), int(offsets[kk + 1]))
        # index before .values: a lazily opened file then reads only this frame's rows
        fr.contact_i = np.asarray(ds["contact_i"][rows].values, dtype=np.int64)
        fr.contact_j = np.asarray(ds["contact_j"][rows].values, dtype=np.int64)
        for name in ("contact_point", "contact_force", "contact_normal", "contact_overlap"):
            if name in ds.variables:
                setattr(fr, name, np.asarray(ds[name][rows].values, dtype=np.float64))
    if boundary_offsets_ is None:
        boundary_offsets_ = boundary_offsets(ds)
    if boundary_offsets_ is not None:
        kk = k % nf
        fr.boundary = np.asarray(ds["boundary"][int(boundary_offsets_[kk]):int(boundary_offsets_[kk + 1])]
                                 .values, dtype=np.float64)
    return fr


def iter_frames(ds: xr.Dataset, frames=None, velocities: bool = True):
    """Yield :class:`Frame` objects for the given frame positions (default all)."""
    off = contact_offsets(ds)
    boff = boundary_offsets(ds)
    idx = range(ds.sizes["frame"]) if frames is None else frames
    for k in idx:
        yield frame_from_dataset(ds, int(k), off, boff, velocities)


def make_trajectory(shapes: Shapes, frames, attrs=None) -> xr.Dataset:
    """Assemble frames into a Dataset with the on-disk layout of docs/data-model.md.

    Useful for synthetic data and tests; velocities, spins and contacts are
    included when every frame has them.
    """
    frames = list(frames)
    if not frames:
        raise MeasureError("frames: at least one frame is needed")
    data = {
        "time": (("frame",), np.array([f.time for f in frames]), {"units": "s", "long_name": "time"}),
        "position": (("frame", "particle", "xy"), np.stack([f.positions for f in frames]),
                     {"units": "m", "long_name": "centroid position"}),
        "angle": (("frame", "particle"), np.stack([f.angles for f in frames]),
                  {"units": "rad", "long_name": "body rotation"}),
        "shape_index": (("particle",), shapes.shape_index, {"units": "1", "long_name": "shape of each particle"}),
        "local_vertices": (("shape", "vertex", "xy"), shapes.local_vertices,
                           {"units": "m", "long_name": "body-frame vertices"}),
        "n_vertices": (("shape",), shapes.n_vertices, {"units": "1", "long_name": "vertex count"}),
        "shape_area": (("shape",), shapes.shape_area, {"units": "m^2", "long_name": "shape area"}),
    }
    if all(f.velocities is not None for f in frames):
        data["velocity"] = (("frame", "particle", "xy"), np.stack([f.velocities for f in frames]),
                            {"units": "m/s", "long_name": "centroid velocity"})
    if all(f.spins is not None for f in frames):
        data["spin"] = (("frame", "particle"), np.stack([f.spins for f in frames]),
                        {"units": "rad/s", "long_name": "angular velocity"})
    if all(f.has_contacts for f in frames):
        data["contact_count"] = (("frame",), np.array([f.contact_i.shape[0] for f in frames]),
                                 {"units": "1", "long_name": "contacts per frame",
                                  "sample_dimension": "contact"})
        data["contact_i"] = (("contact",), np.concatenate([f.contact_i for f in frames]), {"units": "1"})
        data["contact_j"] = (("contact",), np.concatenate([f.contact_j for f in frames]), {"units": "1"})
        for name, unit in (("contact_point", "m"), ("contact_force", "N/m"), ("contact_normal", "1")):
            if all(getattr(f, name) is not None for f in frames):
                data[name] = (("contact", "xy"), np.concatenate([getattr(f, name) for f in frames]),
                              {"units": unit})
        if all(f.contact_overlap is not None for f in frames):
            data["contact_overlap"] = (("contact",), np.concatenate([f.contact_overlap for f in frames]),
                                       {"units": "m^2"})
    if all(f.boundary is not None for f in frames):
        data["boundary_count"] = (("frame",), np.array([len(f.boundary) for f in frames]),
                                  {"units": "1", "long_name": "outline vertices per frame",
                                   "sample_dimension": "boundary_vertex"})
        data["boundary"] = (("boundary_vertex", "xy"), np.concatenate([f.boundary for f in frames]),
                            {"units": "m", "long_name": "specimen outline"})
    return xr.Dataset({k: xr.Variable(*v) for k, v in data.items()},
                      coords={"xy": ["x", "y"]}, attrs=dict(attrs or {}))
