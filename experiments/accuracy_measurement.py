"""The measurement side of the accuracy study (issue 11): how the run analysis' knobs move e_s.

    python experiments/accuracy_measurement.py                       # every finished run, every knob
    python experiments/accuracy_measurement.py --runs /work/runs/accuracy_cost/default --knobs edge_margin
    python experiments/accuracy_measurement.py --grid --markdown table.md

Each finished biaxial run (``status.json`` ``done: true``) is analysed in memory
(:meth:`RunAnalysis.compute`; nothing is written into the run folders) once per
value of one knob, the others at their defaults (:data:`KNOBS`); ``--grid``
adds the placement grid edge_margin x crossing_margin (:data:`GRID`). Per
analysis the table gives the band void ratio ``e_s`` averaged over the plateau
(axial strain >= ``--steady-from``, as ``experiments/accuracy_cost.py``'s
``band_quantities``), its standard deviation over those frames, the particles
in the union of the masks at the mask frame and the width fraction the masks
ended at, the band inclination and width, the union's accumulated shear gamma_s
at the last frame and the analysis' CPU time. The summary gives, per knob and
run, the spread of e_s over the knob's values, to compare with the seed-to-seed
noise floor (the sd of e_s over the default-setting specimens).

``--set active_fraction=0`` gives the rule before issue 11 (every band's masks;
the default keeps only the bands still shearing). Analyses run without fabric
and exact clipping (``BASE``: void ratios and strains only). Results are
cached by run, frame count and options in
``--cache`` (a JSON), so a rerun repeats nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_RUNS = Path("/work/runs/accuracy_cost")
DEFAULT_CACHE = ROOT / "outputs" / "accuracy_measurement.json"
STEADY_FROM = 0.10
NOISE_SETTINGS = ("default", "seed_1", "seed_2")
ACTIVE_FRACTION = 0.5
"""Bands whose shear over the last third of the frames is below this fraction of the most
sheared band's are left out of the ``*_active`` inclination and width."""
BASE = {"fabric": False, "exact_every": 0}

KNOBS = {
    "pixels_per_diameter": [8.0, 16.0, 32.0, 64.0],
    "triangles": ["delaunay", "sized:1", "sized:2", "sized:4"],
    "width_fraction": [0.3, 0.45, 0.6, 0.8, 1.0],
    "width_fraction_fixed": [0.3, 0.45, 0.6, 0.8, 1.0],
    "edge_margin": [0.5, 1.5, 2.5, 3.5],
    "crossing_margin": [0.0, 1.0, 2.0, 3.0],
    "min_particles": [75, 150, 300],
    "mask_frame": [-1, "strain:0.10"],
}
"""Values of each knob; the others stay at the RunAnalysis defaults. ``width_fraction_fixed``
is the width fraction with ``min_particles = 0`` (no widening: the masks keep that width)."""

GRID = {"edge_margin": [0.5, 1.5, 2.5, 3.5], "crossing_margin": [0.0, 1.0, 2.0, 3.0]}
"""The mask placement grid (``--grid``)."""


def knob_options(knob: str, value, axial_strain=None) -> dict:
    """RunAnalysis options (beside :data:`BASE`) for one knob value.

    ``"sized:s"`` is sized triangles of edge s mean diameters; ``"strain:x"``
    (mask_frame) is the first frame whose axial strain reaches x (needs the
    run's ``axial_strain``, (F,)).
    """
    if knob == "triangles":
        if value == "delaunay":
            return {"triangles": "delaunay"}
        kind, size = str(value).split(":")
        return {"triangles": kind, "triangle_size": float(size)}
    if knob == "width_fraction_fixed":
        return {"width_fraction": value, "min_particles": 0}
    if knob == "mask_frame" and isinstance(value, str):
        target = float(value.split(":")[1])
        reached = np.flatnonzero(np.asarray(axial_strain) >= target)
        if reached.size == 0:
            raise ValueError(f"mask_frame {value}: the run never reaches axial strain {target}")
        return {"mask_frame": int(reached[0])}
    return {knob: value}


def plateau_quantities(local, steady_from: float = STEADY_FROM) -> dict:
    """What one analysis gives at the plateau (frames with axial strain >= ``steady_from``).

    ``local`` is :meth:`RunAnalysis.compute`'s Dataset. e_s mean and sd (ddof 1)
    over the plateau frames; inclination (from sigma3, folded into [0, 90] deg)
    and width (mean diameters) over the bands tracked there, as
    ``experiments/accuracy_cost.py``'s ``band_quantities``; gamma_s at the last frame.
    """
    steady = local["axial_strain"].values >= steady_from
    row = {"n_masks": int(local.sizes.get("mask", 0)),
           "masks": [str(m) for m in local["mask"].values] if "mask" in local.coords else [],
           "union_particles": int(local.attrs["mask_particles_at_mask_frame"]),
           "width_fraction_used": float(local.attrs["mask_width_fraction"]),
           "mask_frame": int(local.attrs["mask_frame"])}
    if "e_s" in local and steady.any():
        e_s = local["e_s"].values[steady]
        row.update(e_s=float(np.nanmean(e_s)),
                   e_s_sd=float(np.nanstd(e_s, ddof=1)) if e_s.size > 1 else np.nan,
                   gamma_s=float(local["gamma_s"].values[-1]))
    else:
        row.update(e_s=np.nan, e_s_sd=np.nan, gamma_s=np.nan)
    tracked = local["band_detected"].values[steady].astype(bool)
    incl = np.abs(local["band_inclination"].values[steady])
    incl = np.where(incl > 90.0, 180.0 - incl, incl)
    width = local["band_width_d"].values[steady]
    shear = local["band_active_shear"].values
    active = local["band_active"].values.astype(bool)
    if np.isfinite(shear).any():        # active by the shear test even where active_fraction kept it
        active = active & (shear >= ACTIVE_FRACTION * np.nanmax(shear))
    active = tracked & active[None, :]
    for suffix, sel in (("", tracked), ("_active", active)):
        row["inclination" + suffix] = float(np.nanmean(incl[sel])) if sel.any() else np.nan
        row["width_d" + suffix] = float(np.nanmean(width[sel])) if sel.any() else np.nan
    e_band = local["band_void_ratio"].values[steady] if "band_void_ratio" in local else None
    row["bands"] = {str(b): {"active": int(local["band_active"].values[j]),
                             "shear_window": float(local["band_active_shear"].values[j]),
                             "e": float(np.nanmean(e_band[:, j])) if e_band is not None and
                             np.isfinite(e_band[:, j]).any() else np.nan}
                    for j, b in enumerate(local["band"].values)}
    row["notes"] = str(local.attrs.get("notes", ""))
    return row


def finished_runs(root: Path) -> list[Path]:
    """Run folders below ``root`` whose status.json says done (sorted by name)."""
    out = []
    for p in sorted(Path(root).iterdir()):
        try:
            if json.loads((p / "status.json").read_text()).get("done") and (p / "trajectory.nc").exists():
                out.append(p)
        except (OSError, ValueError):
            continue
    return out


def cases(knobs, grid: bool) -> list[tuple[str, object, dict]]:
    """(knob, value, knob options as a plan) of the sweep; grid cases have knob 'grid'."""
    out = [(k, v, None) for k in knobs for v in KNOBS[k]]
    if grid:
        for em in GRID["edge_margin"]:
            for cm in GRID["crossing_margin"]:
                out.append(("grid", f"e{em:g}/c{cm:g}", {"edge_margin": em, "crossing_margin": cm}))
    return out


def sweep(run_dirs, cases_, cache_path: Path | None = None, steady_from: float = STEADY_FROM,
          log=print, base: dict | None = None) -> list[dict]:
    """Analyse every run at every case; rows of :func:`plateau_quantities` plus run, knob, value, CPU.

    ``base``: RunAnalysis options (beside :data:`BASE`) that every case starts from; a row is
    ``default`` when its options are the base's. Cached by (run folder, frame count,
    options, steady_from): a cached row is not recomputed.
    """
    from dembench.io import open_series, open_trajectory
    from dembench.measure.analysis import RunAnalysis

    cache = {}
    if cache_path is not None and Path(cache_path).exists():
        cache = {_key(**json.loads(k)): v for k, v in json.loads(Path(cache_path).read_text()).items()}
    rows = []
    base = dict(BASE, **(base or {}))
    default = RunAnalysis(**base).options()
    for run_dir in map(Path, run_dirs):
        traj = series = None
        try:
            for knob, value, opts in cases_:
                if traj is None:
                    traj = open_trajectory(run_dir / "trajectory.nc").load()
                    series = open_series(run_dir / "global.nc").load()
                if opts is None:
                    opts = knob_options(knob, value, series["axial_strain"].values)
                options = dict(base, **opts)
                key = _key(str(run_dir.resolve()), int(traj.sizes["frame"]), options, steady_from)
                if key not in cache:
                    t0 = time.perf_counter(), time.process_time()
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore", UserWarning)    # kept in the row's notes
                        local = RunAnalysis(**options).compute(traj, series)
                    wall, cpu = time.perf_counter() - t0[0], time.process_time() - t0[1]
                    cache[key] = dict(plateau_quantities(local, steady_from), cpu_s=cpu, wall_s=wall,
                                      load=os.getloadavg()[0])
                    if cache_path is not None:
                        _write_json(cache_path, cache)
                    log(f"{run_dir.name:>12} {knob}={value}: e_s {cache[key]['e_s']:.4f}, "
                        f"{cache[key]['union_particles']} particles, CPU {cpu:.1f} s")
                rows.append(dict(cache[key], run=run_dir.name, knob=knob, value=value,
                                 default=RunAnalysis(**options).options() == default))
        finally:
            for ds in (traj, series):
                if ds is not None:
                    ds.close()
    return rows


def _key(run: str, frames: int, options: dict, steady_from: float) -> str:
    """Cache key: the run and every RunAnalysis option (so equal analyses share one entry)."""
    from dembench.measure.analysis import RunAnalysis

    return json.dumps({"run": run, "frames": frames, "options": RunAnalysis(**options).options(),
                       "steady_from": steady_from}, sort_keys=True)


def _write_json(path: Path, data):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True, default=float))
    os.replace(tmp, path)


def noise_floor(rows) -> float:
    """Sample sd of e_s over the independent specimens at the default analysis (NaN if < 3)."""
    e = {r["run"]: r["e_s"] for r in rows if r["default"] and r["run"] in NOISE_SETTINGS}
    return float(np.std(list(e.values()), ddof=1)) if len(e) >= 3 else float("nan")


def spreads(rows) -> dict:
    """{knob: {run: max - min of e_s over the knob's values}}."""
    out = {}
    for r in rows:
        out.setdefault(r["knob"], {}).setdefault(r["run"], []).append(r["e_s"])
    return {k: {run: float(np.nanmax(v) - np.nanmin(v)) for run, v in per.items()} for k, per in out.items()}


def _f(x, fmt):
    return "—" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, fmt)


def markdown_table(rows) -> str:
    """One line per knob value and run (the rows of :func:`sweep`)."""
    lines = ["| knob | value | run | e_s (plateau) | sd | union particles | width fraction | masks "
             "| inclination deg | width d | gamma_s end | CPU s |",
             "|---|---|---|---:|---:|---:|---:|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['knob']} | {r['value']} | {r['run']} | {_f(r['e_s'], '.4f')} | "
                     f"{_f(r['e_s_sd'], '.4f')} | {r['union_particles']} | "
                     f"{_f(r['width_fraction_used'], '.2f')} | {' '.join(r['masks'])} | "
                     f"{_f(r['inclination'], '.1f')} | {_f(r['width_d'], '.2f')} | "
                     f"{_f(r['gamma_s'], '.3f')} | {_f(r['cpu_s'], '.1f')} |")
    return "\n".join(lines)


def markdown_pivot(rows) -> str:
    """e_s per knob value (rows) and run (columns), with each knob's spread per run."""
    runs = list(dict.fromkeys(r["run"] for r in rows))
    by = {(r["knob"], str(r["value"]), r["run"]): r for r in rows}
    lines = ["| knob | value | " + " | ".join(runs) + " |", "|---|---|" + "---:|" * len(runs)]
    sp = spreads(rows)
    for knob in dict.fromkeys(r["knob"] for r in rows):
        for value in dict.fromkeys(str(r["value"]) for r in rows if r["knob"] == knob):
            cells = []
            for run in runs:
                r = by.get((knob, value, run))
                cells.append("" if r is None else f"{_f(r['e_s'], '.3f')} ({r['union_particles']})")
            lines.append(f"| {knob} | {value} | " + " | ".join(cells) + " |")
        lines.append(f"| {knob} | **spread** | " + " | ".join(
            _f(sp[knob].get(run), ".3f") for run in runs) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", nargs="*", type=Path, default=None,
                    help=f"run folders (default: every finished one in {DEFAULT_RUNS})")
    ap.add_argument("--knobs", default=",".join(KNOBS), help="comma-separated subset of " + ",".join(KNOBS))
    ap.add_argument("--grid", action="store_true", help="also the edge_margin x crossing_margin grid")
    ap.add_argument("--set", action="append", default=[], metavar="OPTION=VALUE",
                    help="RunAnalysis option every case starts from (repeatable), e.g. active_fraction=0.5")
    ap.add_argument("--steady-from", type=float, default=STEADY_FROM)
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    ap.add_argument("--markdown", type=Path, default=None, help="also write the tables there")
    args = ap.parse_args(argv)
    knobs = [k for k in args.knobs.split(",") if k]
    bad = [k for k in knobs if k not in KNOBS]
    if bad:
        ap.error(f"--knobs: unknown {bad}; choose from {list(KNOBS)}")
    try:
        base = {k: json.loads(v) for k, v in (item.split("=", 1) for item in args.set)}
    except ValueError:
        ap.error(f"--set: expected OPTION=VALUE with a JSON value, got {args.set}")
    runs = args.runs if args.runs is not None else finished_runs(DEFAULT_RUNS)
    if not runs:
        ap.error("no finished run (status.json done: true) to analyse")
    print(f"runs: {[str(r) for r in runs]}; load average {os.getloadavg()[0]:.2f}", flush=True)
    t0 = time.process_time()
    rows = sweep(runs, cases(knobs, args.grid), args.cache, args.steady_from,
                 log=lambda s: print(s, flush=True), base=base)
    cpu_new = time.process_time() - t0
    text = (markdown_pivot(rows) + "\n\n" + markdown_table(rows) +
            f"\n\nNoise floor (sd of e_s over {', '.join(NOISE_SETTINGS)}, default analysis): "
            f"{_f(noise_floor(rows), '.4f')}; CPU of the analyses in the table "
            f"{sum(r['cpu_s'] for r in rows):.0f} s (this call {cpu_new:.0f} s); "
            f"load average {os.getloadavg()[0]:.2f}\n")
    print(text)
    if args.markdown is not None:
        args.markdown.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
