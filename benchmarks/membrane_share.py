#!/usr/bin/env python
"""How much of the platen vs Love-Weber sigma1 gap a smoother membrane could remove.

    python benchmarks/membrane_share.py outputs/experiments/size_effect_medium/size_*/rep_*

The membrane's pressure acts along the outline's inward normal; where the outline is
not vertical it carries vertical load, which the boundary virial's sigma1 (and the
Love-Weber one, equal to it but for the particles' inertia) counts and the platen
stress does not. For every run folder given (its trajectory.nc and global.nc) this
computes that share from the stored outlines over the steady half of the test, at the
pressure sigma3, as it is and with each side's chain smoothed by a running mean over
3 and 10 mean diameters (the platen corners kept): a membrane smooth at the particle
scale (a chain of membrane particles, a spline) would change the share by the first
difference; only one smooth at the specimen's scale by the second. The last column is the
barrel: the mean width (area / height) over the platens' width, less 1. Where the platens
hold the specimen's ends (rough platens: the paper's X-shaped bands) the specimen bulges
between them; for an outline closed by two horizontal platens the share is exactly
p x (1 - mean platen width / mean width), over sigma1 in the table.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dembench.geometry import signed_area


def _platens(outline: np.ndarray) -> np.ndarray:
    """(M,) bool: which segments (point k to k + 1) are the platens, the long horizontal ones."""
    a, b = outline, np.roll(outline, -1, axis=0)
    return (a[:, 1] == b[:, 1]) & (np.abs(b[:, 0] - a[:, 0]) > 0.3 * np.ptp(outline[:, 0]))


def membrane_share(outline: np.ndarray, pressure: float) -> float:
    """sigma_yy (Pa, compression positive) that ``pressure`` on the outline's sides adds.

    ``outline`` (M, 2) is counter-clockwise, the platens its two long horizontal
    segments (as ``MembranePressure.outline`` and trajectory.nc's ``boundary``).
    """
    a, b = outline, np.roll(outline, -1, axis=0)
    t, mid = b - a, 0.5 * (a + b)
    area = abs(signed_area(outline))
    platen = _platens(outline)
    yc = 0.5 * (a[platen, 1].min() + a[platen, 1].max())
    # force on a side segment: pressure x length along the inward normal (-t_y, t_x)
    fy = pressure * t[:, 0]
    return float(-np.sum((fy * (mid[:, 1] - yc))[~platen]) / area)


def barrel(outline: np.ndarray) -> float:
    """Mean width (area / height) over the mean length of the two platen segments, less 1."""
    a, b = outline, np.roll(outline, -1, axis=0)
    platen = _platens(outline)
    height = np.ptp(a[platen, 1])
    return float(abs(signed_area(outline)) / height / np.mean(np.abs(b[platen, 0] - a[platen, 0])) - 1.0)


def smoothed(outline: np.ndarray, window: float) -> np.ndarray:
    """The outline with each side's x a running mean over ``window`` (m) in y; platens kept."""
    platen = _platens(outline)
    corner = np.zeros(len(outline), bool)
    corner[platen] = True
    corner[np.roll(platen, 1)] = True
    out = outline.copy()
    xc = np.median(outline[:, 0])
    for side in (outline[:, 0] > xc, outline[:, 0] <= xc):
        idx = np.flatnonzero(side & ~corner)
        ys, xs = outline[idx, 1], outline[idx, 0]
        out[idx, 0] = [xs[np.abs(ys - yy) <= 0.5 * window].mean() for yy in ys]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+", help="biaxial run folders")
    ap.add_argument("--every", type=int, default=3, help="use every n-th steady frame (3)")
    args = ap.parse_args(argv)

    import xarray as xr

    from dembench.io.readers import open_trajectory, ragged_offsets, read_frame, read_static
    from dembench.measure.trajectory import Shapes

    print("run | frames | (virial - platen) / platen, measured | outline's share | smoothed 3 d | 10 d"
          " | barrel")
    print("---|---:|---:|---:|---:|---:|---:")
    for run in args.runs:
        with open_trajectory(run / "trajectory.nc") as ds, \
                xr.open_dataset(run / "global.nc", engine="netcdf4") as g:
            st = read_static(ds)
            d = Shapes(np.asarray(st["shape_index"], np.int64), st["local_vertices"],
                       st["n_vertices"], st["shape_area"]).mean_diameter
            eps = g["axial_strain"].values
            platen = g["sigma1_boundary"].values
            pressure = float(np.median(g["sigma3_boundary"].values[1:]))
            frames = [k for k in range(1, len(eps)) if eps[k] >= 0.5 * eps.max()][::args.every]
            rows = []
            boff = ragged_offsets(ds, "boundary_count")
            for k in frames:
                b = read_frame(ds, k, boundary_offsets=boff, velocities=False, contacts=False).boundary
                rows.append([g["sigma1_boundary_virial"].values[k] / platen[k] - 1.0,
                             *(membrane_share(o, pressure) / platen[k]
                               for o in (b, smoothed(b, 3 * d), smoothed(b, 10 * d))),
                             barrel(b)])
        m = np.mean(rows, axis=0)
        print(f"{run} | {len(frames)} | " + " | ".join(f"{100 * v:+.2f} %" for v in m))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
