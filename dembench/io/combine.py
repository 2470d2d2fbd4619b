"""An experiment's members merged into one labelled dataset (docs/experiments.md).

:func:`combine` reads each member's ``global.nc``, ``local.nc``, ``specimen.nc``
and ``status.json`` and writes ``combined.nc`` (through a temporary name and a
rename); :func:`open_experiment` opens it. Values are the members' own frame
values, never interpolated: members of one protocol store their frames at the
same axial strains (within a small fraction of the frame spacing; the largest
difference is the attribute ``axial_strain_spread``), so the coordinate
``axial_strain`` is the frame-wise median over the complete members and each
member's own frame strains are kept as ``member_axial_strain``.

A member that has not finished (no ``status.json`` with ``done``) is NaN in
every measured variable and ``complete = False``; its planned deposit seed,
size and folder are still filled in. Measured variables are float64 (NaN:
missing), integer ones included.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from .. import __version__
from ..geometry import nearest_angle

COMBINED = "combined.nc"
#: per-frame variables of local.nc that repeat global.nc's (kept once, from global.nc)
SAME_IN_BOTH = ("time", "step")
#: per-member scalars taken from the member's specimen file
SPECIMEN_SCALARS = ("delta_measured", "anisotropy")


def _status(run_dir: Path) -> dict:
    try:
        return json.loads((run_dir / "status.json").read_text())
    except (OSError, ValueError):
        return {}


def _member_data(run_dir: Path) -> dict | None:
    """The member's frame arrays by kind, or None when it has not finished."""
    from .readers import open_series

    status = _status(run_dir)
    if not status.get("done"):
        return None
    out = {"frame": {}, "frame_band": {}, "band": {}, "attrs": {}, "status": status}
    with open_series(run_dir / "global.nc") as g:
        eps = np.asarray(g["axial_strain"].values, dtype=np.float64)
        for name, v in g.data_vars.items():
            if v.dims == ("frame",) and name != "axial_strain":
                out["frame"][name] = np.asarray(v.values, dtype=np.float64)
                out["attrs"][name] = dict(v.attrs)
    out["axial_strain"] = eps
    local = run_dir / "local.nc"
    if local.exists():
        with xr.open_dataset(local, engine="netcdf4") as loc:
            out["bands"] = np.asarray(loc["band"].values) if "band" in loc.dims else np.zeros(0)
            out["analysis_cpu_time"] = float(loc.attrs.get("cpu_detection_s", np.nan)) \
                + float(loc.attrs.get("cpu_measures_s", np.nan))
            for name, v in loc.data_vars.items():
                if name in SAME_IN_BOTH:
                    continue
                key = f"local_{name}" if name in out["frame"] else name
                if v.dims == ("frame",):
                    out["frame"][key] = np.asarray(v.values, dtype=np.float64)
                elif v.dims == ("frame", "band"):
                    out["frame_band"][key] = np.asarray(v.values, dtype=np.float64)
                elif v.dims == ("band",):
                    out["band"][key] = np.asarray(v.values, dtype=np.float64)
                elif v.dims == ("frame", "band", "xy"):
                    for j, axis in enumerate(("x", "y")):
                        out["frame_band"][f"{key}_{axis}"] = np.asarray(v.values[..., j],
                                                                        dtype=np.float64)
                        out["attrs"][f"{key}_{axis}"] = dict(v.attrs)
                    continue
                else:
                    continue            # the masks' definitions stay in local.nc
                out["attrs"][key] = dict(v.attrs)
    with xr.open_dataset(run_dir / "specimen.nc", engine="netcdf4") as sp:
        out["specimen"] = {k: (v.item() if hasattr(v, "item") else v) for k, v in sp.attrs.items()}
    return out


def combine(members, kind: str, out=None, attrs: dict | None = None) -> xr.Dataset:
    """Merge finished members into the dataset of docs/experiments.md.

    Parameters
    ----------
    members : iterable of (Member, run_dir) pairs (``dembench.experiment.Member``:
        factor, replicate, deposit_seed, n_particles)
    kind : ``size_effect`` (factor dimension ``size``) or ``bedding_sweep`` (``delta``)
    out : path of the file to write (temporary name, then rename); None: write nothing
    attrs : attributes of the dataset (scale, protocol settings, preset...)

    Returns
    -------
    xarray.Dataset with dimensions (F, replicate, axial_strain, band), F = size or delta
    """
    from ..experiment import FACTOR

    if kind not in FACTOR:
        raise ValueError(f"kind = {kind!r}: allowed values {tuple(FACTOR)}")
    fdim = FACTOR[kind]
    members = [(m, Path(d)) for m, d in members]
    if not members:
        raise ValueError("members: none given")
    keys = [(m.factor, m.replicate) for m, _ in members]
    if len(set(keys)) != len(keys):
        raise ValueError("members: two members have the same factor and replicate")
    factors = sorted({m.factor for m, _ in members})
    reps = sorted({m.replicate for m, _ in members})
    fi = {f: i for i, f in enumerate(factors)}
    ri = {r: i for i, r in enumerate(reps)}
    nf, nr = len(factors), len(reps)
    data = {(m.factor, m.replicate): _member_data(d) for m, d in members}
    done = [v for v in data.values() if v is not None]

    n_frames = max((len(v["axial_strain"]) for v in done), default=0)
    bands = max((v.get("bands", np.zeros(0)) for v in done), key=len, default=np.zeros(0))
    nb = len(bands)
    member_eps = np.full((nf, nr, n_frames), np.nan)
    for (f, r), v in data.items():
        if v is not None:
            member_eps[fi[f], ri[r], :len(v["axial_strain"])] = v["axial_strain"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)     # frames no complete member has
        eps = np.nanmedian(member_eps.reshape(-1, n_frames), axis=0) if n_frames \
            else np.zeros(0)
    spread = float(np.nanmax(np.abs(member_eps - eps))) if done else float("nan")

    def names(part):
        seen = {}
        for v in done:
            for name in v[part]:
                seen.setdefault(name, v["attrs"].get(name, {}))
        return seen

    shapes = {"frame": (nf, nr, n_frames), "frame_band": (nf, nr, n_frames, nb),
              "band": (nf, nr, nb)}
    dims = {"frame": (fdim, "replicate", "axial_strain"),
            "frame_band": (fdim, "replicate", "axial_strain", "band"),
            "band": (fdim, "replicate", "band")}
    variables = {}
    for part in ("frame", "frame_band", "band"):
        for name, var_attrs in names(part).items():
            arr = np.full(shapes[part], np.nan)
            for (f, r), v in data.items():
                if v is None or name not in v[part]:
                    continue
                x = v[part][name]
                idx = (fi[f], ri[r]) + tuple(slice(0, s) for s in x.shape)
                arr[idx] = x
            variables[name] = xr.Variable(dims[part], arr, attrs=_cf(var_attrs))
    variables["member_axial_strain"] = xr.Variable(
        dims["frame"], member_eps, attrs=dict(units="1", long_name="the member's own axial "
                                              "strain (H0 - H) / H0 at this frame"))

    def per_member(fill, dtype, get):
        arr = np.full((nf, nr), fill, dtype=dtype)
        for (m, d) in members:
            v = data[(m.factor, m.replicate)]
            value = get(m, d, v)
            if value is not None:
                arr[fi[m.factor], ri[m.replicate]] = value
        return arr

    def spec(key):
        return lambda m, d, v: None if v is None else v["specimen"].get(key)

    def stat(key):
        return lambda m, d, v: None if v is None else v["status"].get(key)

    meta = {
        "deposit_seed": (per_member(-1, np.int64, lambda m, d, v: m.deposit_seed),
                         dict(units="1", long_name="seed of the replicate's deposit (-1: none)")),
        "n_particles": (per_member(-1, np.int64, lambda m, d, v: m.n_particles),
                        dict(units="1", long_name="particles in the specimen")),
        "delta_measured": (per_member(np.nan, np.float64, spec("delta_measured")),
                           dict(units="degree", long_name="long-axis fabric direction after "
                                "consolidation, from the bedding plane's zero")),
        "delta_trimmed": (per_member(np.nan, np.float64, lambda m, d, v: None if v is None
                                     else nearest_angle(v["specimen"].get("before_delta", np.nan), m.delta)),
                          dict(units="degree", long_name="long-axis fabric direction of the "
                               "trimmed specimen, before consolidation")),
        "bedding_correction": (per_member(np.nan, np.float64, lambda m, d, v: None if v is None
                                          else v["specimen"].get("bedding_correction", 0.0)),
                               dict(units="degree", long_name="turn beyond delta that aligned "
                                    "the trimmed fabric with delta: of the deposit (the sweep; "
                                    "the size effect's A) or within A (its B and C; A's own in "
                                    "the specimen's parent_bedding_correction); 0: turned by "
                                    "delta")),
        "anisotropy": (per_member(np.nan, np.float64, spec("anisotropy")),
                       dict(units="1", long_name="anisotropy of the long-axis fabric after "
                            "consolidation (eigenvalue difference / sum)")),
        "anisotropy_trimmed": (per_member(np.nan, np.float64, spec("before_anisotropy")),
                               dict(units="1", long_name="anisotropy of the long-axis fabric of "
                                    "the trimmed specimen, before consolidation")),
        "bedding_cuts": (per_member(-1, np.int64, lambda m, d, v: None if v is None
                                    else v["specimen"].get("bedding_cuts", 1)),
                         dict(units="1", long_name="specimens cut and consolidated for this "
                              "member, of which the one nearest its bedding was kept (-1: none)")),
        "initial_void_ratio": (per_member(np.nan, np.float64, lambda m, d, v: None if v is None
                                          else v["frame"].get("void_ratio", [np.nan])[0]),
                               dict(units="1", long_name="global.nc void_ratio at the first "
                                    "frame")),
        "initial_void_ratio_interior": (per_member(np.nan, np.float64, lambda m, d, v: None
                                                   if v is None else v["frame"].get(
                                                       "void_ratio_interior", [np.nan])[0]),
                                        dict(units="1", long_name="global.nc "
                                             "void_ratio_interior at the first frame")),
        "cpu_time": (per_member(np.nan, np.float64, stat("cpu_time")),
                     dict(units="s", long_name="CPU time of the biaxial run (status.json)")),
        "wall_time": (per_member(np.nan, np.float64, stat("wall_time")),
                      dict(units="s", long_name="wall time of the biaxial run (status.json)")),
        "specimen_cpu_time": (per_member(np.nan, np.float64, spec("made_cpu_time_s")),
                              dict(units="s", long_name="CPU time of the specimen's "
                                   "consolidation (and its deposit, when this member made "
                                   "it)")),
        "analysis_cpu_time": (per_member(np.nan, np.float64, lambda m, d, v: None if v is None
                                         else v.get("analysis_cpu_time")),
                              dict(units="s", long_name="CPU time of the run analysis "
                                   "(local.nc: detection and measures)")),
        "complete": (per_member(False, bool, lambda m, d, v: v is not None),
                     dict(long_name="the member finished (status.json done)")),
        "run_dir": (per_member("", object, lambda m, d, v: str(d)),
                    dict(long_name="the member's run folder")),
    }
    for name, (arr, a) in meta.items():
        variables[name] = xr.Variable((fdim, "replicate"), arr, attrs=a)

    fcoord = np.asarray(factors, dtype=np.int64 if kind == "size_effect" else np.float64)
    coords = {fdim: (fdim, fcoord, dict(units="1" if kind == "size_effect" else "degree",
                                        long_name="number of particles" if kind == "size_effect"
                                        else "bedding plane angle delta")),
              "replicate": ("replicate", np.asarray(reps, dtype=np.int64),
                            dict(long_name="independent deposit")),
              "axial_strain": ("axial_strain", eps,
                               dict(units="1", long_name="axial strain (H0 - H) / H0, "
                                    "compression positive (median over the members)")),
              "band": ("band", np.arange(nb, dtype=np.int64),
                       dict(long_name="band slot of the run analysis")),
              "band_label": ("band", np.asarray([str(b) for b in bands], dtype=object),
                             dict(long_name="the slot's label in local.nc"))}
    ds = xr.Dataset(variables, coords=coords)
    ds.attrs.update(dict(attrs or {}), experiment=kind, dembench_version=__version__,
                    members=len(members), members_complete=len(done),
                    axial_strain_spread=spread, Conventions="CF-1.8",
                    title=f"dembench experiment {kind}: its members' global and local measures")
    if out is not None:
        write_dataset_atomic(ds, out)
    return ds


def _cf(a: dict) -> dict:
    """The attributes worth carrying over (units, names), not encoding leftovers."""
    return {k: v for k, v in a.items() if k in ("units", "long_name", "standard_name",
                                                   "description", "comment")}


def write_dataset_atomic(ds: xr.Dataset, path) -> Path:
    """Write ``ds`` as netCDF4 through a temporary name and a rename."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    enc = {name: {"zlib": True, "complevel": 4} for name, v in ds.data_vars.items()
           if v.dtype.kind == "f"}
    ds.to_netcdf(tmp, engine="netcdf4", encoding=enc)
    os.replace(tmp, path)
    return path


def open_experiment(path) -> xr.Dataset:
    """An experiment's combined dataset (``combined.nc``, or the folder that holds it).

    Loaded into memory and the file closed, so that the experiment can be
    combined again while a notebook holds the dataset.

    >>> ds = dembench.open_experiment("outputs/experiments/size_effect_reduced")
    >>> ds["void_ratio"].mean("replicate").plot.line(x="axial_strain")
    """
    p = Path(path)
    if p.is_dir():
        p = p / COMBINED
    if not p.exists():
        raise FileNotFoundError(f"{p}: no combined dataset; run the experiment's command (it "
                                f"combines its members at the end), or "
                                f"dembench.io.combine.combine_experiment(folder)")
    with xr.open_dataset(p, engine="netcdf4") as ds:
        return ds.load()


def combine_experiment(folder) -> xr.Dataset:
    """Combine the members of the experiment in ``folder`` (its ``experiment.json``)."""
    from ..experiment import Protocol

    folder = Path(folder)
    plan = json.loads((folder / "experiment.json").read_text())
    protocol = Protocol(**plan["protocol"])
    members = [(m, folder / m.name) for m in protocol.members()]
    return combine(members, protocol.kind, folder / COMBINED, attrs=plan.get("attrs", {}))
