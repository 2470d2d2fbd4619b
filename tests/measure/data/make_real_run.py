"""Write the reduced copy of a real run that tests/measure/test_real_run.py reads.

    python tests/measure/data/make_real_run.py /work/runs/mainjob [every]

From the README main job's run directory (1500 pentagons to 15 %, 150 frames) it keeps
every ``every``-th frame (default 5) and the last, with what the band detection and the
void ratios need: positions and angles (float32), the outline, step and time, the
static shapes, and global.nc's axial strain, stress ratio and void ratios. Bands need
about this many particles and this much strain to form (a 400-particle specimen to 10 %
shows one noisy band), which takes minutes to simulate; the analysis of this copy
takes seconds.
"""

import sys
from pathlib import Path

import numpy as np
import xarray as xr

from dembench.io import open_series, open_trajectory


def main(src, every=5):
    src = Path(src)
    out = Path(__file__).parent / "real_run"
    out.mkdir(exist_ok=True)
    t = open_trajectory(src / "trajectory.nc")
    nf = t.sizes["frame"]
    keep = sorted(set(range(0, nf, every)) | {nf - 1})
    off = np.zeros(nf + 1, dtype=np.int64)
    np.cumsum(t["boundary_count"].values, out=off[1:])
    bnd = np.concatenate([t["boundary"].values[off[k]:off[k + 1]] for k in keep])
    ds = xr.Dataset(
        {name: t[name].load() for name in ("shape_index", "local_vertices", "n_vertices", "shape_area")},
        attrs={**t.attrs, "reduced_from": str(src), "frames_kept": f"every {every}-th and the last"})
    for name in ("step", "time", "position", "angle", "boundary_count"):
        ds[name] = t[name].isel(frame=keep).load()
    ds["boundary"] = xr.DataArray(bnd, dims=("boundary_vertex", "xy"), attrs=t["boundary"].attrs)
    for k in ("n_frames_valid", "n_boundary_vertices_valid", "n_contacts_valid"):
        ds.attrs.pop(k, None)
    enc = {n: {"zlib": True, "complevel": 9} for n in ds.data_vars}
    for n in ("position", "angle", "boundary"):
        enc[n]["dtype"] = "float32"
    ds.to_netcdf(out / "trajectory.nc", encoding=enc)
    g = open_series(src / "global.nc")
    gs = xr.Dataset({n: g[n].isel(frame=keep).load() for n in
                     ("step", "time", "axial_strain", "stress_ratio", "volumetric_strain",
                      "void_ratio_direct") + (("void_ratio",) if "void_ratio" in g else ())},
                    attrs={"title": "dembench global measures (reduced copy)"})
    gs.to_netcdf(out / "global.nc", encoding={n: {"zlib": True} for n in gs.data_vars})
    print(out, [p.stat().st_size for p in out.iterdir()])


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 5)
