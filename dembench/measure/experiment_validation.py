"""The validation of a combined experiment (issue 14): the seed paper's claims judged by statistics.

Input is the combined dataset of docs/experiments.md (dimensions ``size`` or
``delta``, ``replicate``, ``axial_strain``, ``band``); :func:`validate` returns a
JSON-able report and :func:`markdown_report` its Markdown. The statistics are
:mod:`dembench.measure.statistics`; what is tested, and how, is stated in the
report itself (``settings``, and every test's ``test`` entry).

1. Per run and quantity: the start of the steady state and the steady mean with its
   autocorrelation-corrected standard error (:func:`~dembench.measure.statistics.steady_state`).
2. Global steady volumetric strain and void ratio across the factor: per factor value
   the mean over replicates and its standard error, the spread (largest - smallest
   factor mean), the ordering, a trend (slope on log10 size, or on delta) and an F-test.
3. Where the global volumetric-strain curves of the factor values split
   (:func:`~dembench.measure.statistics.split_strain`).
4. The steady band void ratio e_s: per run mean, statistical error and the
   measurement's systematics (spread over a family of mask placements re-analysed
   from the run folders, :func:`placement_family`); equivalence across the factor by
   TOST at +-``margin``, at the default placement and at every placement of the family.
5. Band inclination and width per factor value against Mohr-Coulomb, Roscoe and Arthur
   with each run's own friction angle (peak stress ratio) and dilatancy angle (largest
   dilation rate); the global axial strain vs the band's accumulated shear (Fig. 9).

Members with ``complete == False`` are left out (the report counts them).
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import numpy as np

from ..checks import check_choice
from ._common import MeasureError
from .global_measures import VOID_RATIO_DEFINITIONS
from . import statistics as st

PAPER = {
    "split_strain": 0.04,
    "split_tolerance": (0.02, 0.06),
    "e_s": 0.30,
    "gamma_s_range": (1.2, 3.7),
    "most_dilative_delta": (0.0, 15.0),
}
"""The seed paper's numbers the report sets the results against (split tolerance: a factor 1.5
either side of 4 %, stated before any run was judged)."""

SPECIMEN_CRITERIA = {"delta_tolerance": 2.0, "anisotropy_tolerance": 0.10,
                     "initial_void_ratio": 0.173, "void_ratio_tolerance": 0.005}
"""What a specimen must carry after consolidation (issue 14): its bedding angle within 2 deg of
the nominal delta, the anisotropy of its long-axis fabric within 10 % of its trimmed cut's (the
consolidation keeps the fabric) and of the experiment's median (one fabric intensity for every
specimen), and the paper's initial void ratio 0.173 within 0.005 (global.nc's first frame, on the
definition the experiment consolidated to: the dataset's ``void_ratio_definition``, outline when
absent)."""

BOUNDARY_CRITERIA = {"sigma3_rms": 0.02, "sigma1_agreement": 0.03, "steady_from": 0.5}
"""What the membrane must do (issue 14): hold sigma3, the lateral stress of its own loads
(``sigma3_membrane``), within 2 % RMS of the pressure over the test (every frame after the
first), and the platen stress within 3 % of the Love-Weber sigma1 in the steady state, here the
frames from ``steady_from`` x the run's last axial strain on (the global curves' steady states
start at 5-10 % of 24 %). The same 3 % bounds the Love-Weber sigma1 of all forces against the
boundary virial (platens and membrane), what the platen criterion stands for once the membrane's
vertical share on a bulged outline is counted."""

VIRIAL_VARIABLES = ("sigma1_boundary", "sigma1_boundary_virial", "sigma1_love_weber_all")

PLACEMENT_FAMILY = [{"edge_margin": em, "crossing_margin": cm}
                    for em in (0.5, 1.5, 2.5) for cm in (0.0, 1.0)]
"""Mask placements whose spread of e_s is the measurement's systematic error: the distance kept
from the specimen's edge (0.5, 1.5 = default, 2.5 mean diameters) x the extra clearance from the
band crossing (0 = default, 1 d), the range docs/local-measures.md ("What remains") calls near the
rule. Every other RunAnalysis option stays at its default."""

PLACEMENT_BASE = {"fabric": False, "exact_every": 0}
"""Options of the placement re-analyses beside the placement: void ratios and strains only."""

GLOBAL_QUANTITIES = ("volumetric_strain", "void_ratio")

FORMATION_WINDOW = 0.01
"""Axial strain after a band's formation over which its inclination and width "at formation" are
averaged (single frames scatter by a few degrees)."""


# --------------------------------------------------------------------------- dataset access

def factor_name(ds) -> str:
    """'size' or 'delta': the factor dimension of a combined dataset."""
    names = [d for d in ("size", "delta") if d in ds.dims]
    if len(names) != 1:
        raise MeasureError(f"dataset: expected exactly one of the dimensions 'size', 'delta'; "
                           f"got dimensions {list(ds.dims)}")
    for need in ("replicate", "axial_strain"):
        if need not in ds.dims:
            raise MeasureError(f"dataset: missing the dimension {need!r} (docs/experiments.md)")
    return names[0]


def _complete(ds, factor) -> np.ndarray:
    shape = (ds.sizes[factor], ds.sizes["replicate"])
    if "complete" not in ds:
        return np.ones(shape, dtype=bool)
    return np.asarray(ds["complete"].transpose(factor, "replicate").values, dtype=bool)


def _grid(ds, var, factor) -> np.ndarray:
    """(F, R, frames) values of a per-frame variable."""
    return np.asarray(ds[var].transpose(factor, "replicate", "axial_strain").values, dtype=np.float64)


def blocked_design(ds, factor) -> bool:
    """True when replicate r of every factor value comes from one deposit (the same ``deposit_seed``)."""
    if "deposit_seed" not in ds:
        return False
    seeds = np.asarray(ds["deposit_seed"].transpose(factor, "replicate").values)
    return bool(seeds.shape[0] > 1 and np.all(seeds == seeds[:1]))


def _last_finite_segment(x) -> int:
    """Start of the last contiguous run of finite values (len(x) if none)."""
    ok = np.isfinite(np.asarray(x, dtype=np.float64))
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return len(ok)
    end = idx[-1]
    k = end
    while k > 0 and ok[k - 1]:
        k -= 1
    return int(k)


def _steady(x, eps, min_frames, skip_gaps: bool = False, **kw) -> dict | None:
    """steady_state of x as a dict (``start`` indexes x); None when too short.

    Over the last finite segment of x, or (``skip_gaps``) over every finite
    frame in order, for a band's series, which has gaps where the band was not
    tracked.
    """
    x = np.asarray(x, dtype=np.float64)
    if skip_gaps:
        idx = np.flatnonzero(np.isfinite(x))
    else:
        last = np.flatnonzero(np.isfinite(x))
        idx = np.arange(_last_finite_segment(x), last[-1] + 1) if last.size else last
    if idx.size < max(10, min_frames):
        return None
    res = st.steady_state(x[idx], eps[idx], min_frames=min_frames, **kw).to_dict()
    res["start"] = int(idx[res["start"]])
    res["mser_start"] = int(idx[res["mser_start"]])
    res["n_gaps"] = int(idx[-1] - idx[0] + 1 - idx.size)
    return res


def _fold(incl):
    a = np.abs(np.asarray(incl, dtype=np.float64))
    return np.where(a > 90.0, 180.0 - a, a)


# --------------------------------------------------------------------------- placements

def placement_key(run_dir, frames: int, options: dict) -> str:
    """The cache key of one analysis: the run's member name, its frames and the options.

    The member name is the folder's last two components (``size_800/rep_0``), so a
    cache stays valid when the experiment folder is moved or shipped without its runs.
    """
    member = "/".join(Path(run_dir).resolve().parts[-2:])
    return json.dumps({"run": member, "frames": int(frames),
                       "options": dict(sorted(options.items()))}, sort_keys=True)


def _cached_rows(cache: dict, run_dir, family) -> list | None:
    """The family's rows for a run folder that is not there, from the cache (None: not all cached)."""
    rows = []
    for place in family:
        options = dict(PLACEMENT_BASE, **place)
        found = [v for k, v in cache.items()
                 if json.loads(k) | {"frames": 0} == json.loads(placement_key(run_dir, 0, options))]
        if len(found) != 1:
            return None
        rows.append(dict(found[0], options=place))
    return rows


def placement_family(run_dirs, cache_path=None, family=None, log=print) -> dict:
    """e_s series of each run at each mask placement of ``family``, re-analysed from the run folders.

    Parameters
    ----------
    run_dirs : iterable of path
        Run folders (trajectory.nc and global.nc).
    cache_path : path, optional
        JSON cache of the analyses (written after each, through a temporary
        name), keyed by :func:`placement_key`; an analysis already there is not
        repeated, and a run folder that is not there (a shipped dataset) is
        answered from it.
    family : list of dict
        RunAnalysis placement options (default :data:`PLACEMENT_FAMILY`).

    Returns
    -------
    dict
        {run_dir (str, as given): {"placements": [{"options", "e_s" (frames,),
        "axial_strain", "union_particles", "notes"} | {"options", "error"}]}},
        or {run_dir: {"error": reason}} for a folder that cannot be read.
    """
    family = PLACEMENT_FAMILY if family is None else family
    cache = {}
    if cache_path is not None and Path(cache_path).exists():
        cache = json.loads(Path(cache_path).read_text())
    out = {}
    for run_dir in run_dirs:
        rd = Path(run_dir)
        if not (rd / "trajectory.nc").exists() or not (rd / "global.nc").exists():
            rows = _cached_rows(cache, rd, family)
            out[str(run_dir)] = {"error": f"no trajectory.nc / global.nc in {rd}, and not all "
                                          f"its placements in the cache"} \
                if rows is None else {"placements": rows}
            continue
        from ..io import open_series, open_trajectory
        from .analysis import RunAnalysis
        import warnings

        rows = []
        traj = series = None
        try:
            traj = open_trajectory(rd / "trajectory.nc")
            nf = int(traj.sizes["frame"])
            for place in family:
                options = dict(PLACEMENT_BASE, **place)
                key = placement_key(rd, nf, options)
                if key not in cache:
                    if series is None:
                        traj = traj.load()
                        series = open_series(rd / "global.nc").load()
                    t0 = time.process_time()
                    try:
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore", UserWarning)
                            local = RunAnalysis(**options).compute(traj, series)
                        cache[key] = {"e_s": [float(v) for v in local["e_s"].values],
                                      "axial_strain": [float(v) for v in local["axial_strain"].values],
                                      "union_particles": int(local.attrs["mask_particles_at_mask_frame"]),
                                      "notes": str(local.attrs.get("notes", "")),
                                      "cpu_s": time.process_time() - t0}
                    except (MeasureError, KeyError, ValueError) as exc:
                        cache[key] = {"error": f"{type(exc).__name__}: {exc}"}
                    if cache_path is not None:
                        _write_json(cache_path, cache)
                    if log is not None:
                        c = cache[key]
                        log(f"{rd.name} {place}: " + (f"{c['union_particles']} particles, CPU {c['cpu_s']:.1f} s"
                                                      if "error" not in c else c["error"]))
                rows.append(dict(cache[key], options=place))
        except OSError as exc:
            out[str(run_dir)] = {"error": f"{type(exc).__name__}: {exc}"}
            continue
        finally:
            for d in (traj, series):
                if d is not None:
                    d.close()
        out[str(run_dir)] = {"placements": rows}
    return out


def _write_json(path, data):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(_jsonable(data), indent=1, sort_keys=True))
    os.replace(tmp, path)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return [_jsonable(v) for v in x.tolist()]
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return None if not np.isfinite(x) else float(x)
    return x


# --------------------------------------------------------------------------- per factor value

def _per_factor(values, n_min: int = 2, fallback_se=None) -> list[dict]:
    """Mean, sd and standard error over replicates per factor value; values (F, R) with NaN = missing.

    With fewer than ``n_min`` replicates the standard error is the single run's
    (``fallback_se`` (F, R)) and ``se_from`` says so.
    """
    out = []
    for f in range(values.shape[0]):
        v = values[f][np.isfinite(values[f])]
        row = {"n": int(v.size), "mean": float(v.mean()) if v.size else float("nan")}
        if v.size >= n_min:
            row.update(sd=float(np.std(v, ddof=1)), se=float(np.std(v, ddof=1) / math.sqrt(v.size)),
                       se_from="replicates")
        elif v.size == 1 and fallback_se is not None:
            s = fallback_se[f][np.isfinite(values[f])]
            row.update(sd=float("nan"), se=float(s[0]), se_from="the run's autocorrelation-corrected error")
        else:
            row.update(sd=float("nan"), se=float("nan"), se_from="none")
        out.append(row)
    return out


def _spread(rows) -> dict:
    means = np.array([r["mean"] for r in rows])
    ses = np.array([r["se"] for r in rows])
    if np.sum(np.isfinite(means)) < 2:
        return {"spread": float("nan"), "spread_se": float("nan")}
    hi, lo = int(np.nanargmax(means)), int(np.nanargmin(means))
    return {"spread": float(means[hi] - means[lo]), "spread_se": float(math.hypot(ses[hi], ses[lo])),
            "largest_at": hi, "smallest_at": lo}


# --------------------------------------------------------------------------- the validation

def validate(ds, placements: dict | None = None, *, margin: float = 0.01, alpha: float = 0.05,
             min_frames: int = 10, dilation_window: float = 0.01) -> dict:
    """The validation report of a combined dataset (a JSON-able dict).

    Parameters
    ----------
    ds : xarray.Dataset
        The combined dataset (docs/experiments.md).
    placements : dict, optional
        :func:`placement_family`'s result (keyed by the dataset's ``run_dir``);
        without it the e_s systematics are reported as not measured.
    margin : float
        Equivalence margin of the band void ratio (TOST), in void ratio.
    alpha : float
        Level of every test.
    min_frames : int
        Fewest frames a steady window must hold.
    dilation_window : float
        Axial-strain window of the dilation-rate fit (psi).
    """
    if not margin > 0:
        raise MeasureError(f"margin: expected > 0, got {margin}")
    if not 0 < alpha < 1:
        raise MeasureError(f"alpha: expected in (0, 1), got {alpha}")
    factor = factor_name(ds)
    fvals = np.asarray(ds[factor].values)
    reps = np.asarray(ds["replicate"].values)
    eps = np.asarray(ds["axial_strain"].values, dtype=np.float64)
    complete = _complete(ds, factor)
    blocked = blocked_design(ds, factor)
    nF, nR = complete.shape
    has = {v: v in ds for v in ("volumetric_strain", "void_ratio", "stress_ratio", "e_s", "gamma_s",
                                "band_inclination", "band_width_d")}
    missing = [v for v, ok in has.items() if not ok]
    run_dirs = (np.asarray(ds["run_dir"].transpose(factor, "replicate").values).astype(str)
                if "run_dir" in ds else np.full((nF, nR), "", dtype=object))

    # ---------------------------------------------------------------- 1. per run
    runs = []
    grids = {v: _grid(ds, v, factor) for v in ("volumetric_strain", "void_ratio", "stress_ratio",
                                                "e_s", "gamma_s") if has[v]}
    band_incl = band_width = None
    if has["band_inclination"]:
        band_incl = np.asarray(ds["band_inclination"].transpose(factor, "replicate", "axial_strain",
                                                                "band").values, dtype=np.float64)
    if has["band_width_d"]:
        band_width = np.asarray(ds["band_width_d"].transpose(factor, "replicate", "axial_strain", "band").values,
                                dtype=np.float64)
    detected = None
    if "band_detected" in ds:
        detected = np.asarray(ds["band_detected"].transpose(factor, "replicate", "axial_strain", "band").values)
        detected = np.nan_to_num(detected.astype(np.float64)) > 0
    formed_at = np.full((nF, nR), -np.inf)     # earliest formation among the active bands
    if "formed_axial_strain" in ds:
        fa = np.asarray(ds["formed_axial_strain"].transpose(factor, "replicate", "band").values, dtype=np.float64)
    active = None
    if "band_active" in ds:
        active = np.nan_to_num(np.asarray(ds["band_active"].transpose(factor, "replicate", "band").values,
                                          dtype=np.float64)) > 0
    per = {k: np.full((nF, nR), np.nan) for k in
           ("volumetric_strain", "void_ratio", "e_s", "volumetric_strain_sem", "void_ratio_sem", "e_s_sem",
            "e_s_sys", "phi", "psi", "inclination", "inclination_sem", "width_d", "width_d_sem",
            "gamma_s_end", "strain_end", "inclination_formed", "width_d_formed", "e_s_start_strain", "gamma_s_at_e_s_start",
            "mohr_coulomb", "roscoe", "arthur")}
    if "formed_axial_strain" in ds:
        use = active if active is not None else np.ones(fa.shape, dtype=bool)
        with np.errstate(invalid="ignore"):
            formed_at = np.where((use & np.isfinite(fa)).any(axis=2),
                                 np.nanmin(np.where(use, fa, np.nan), axis=2), -np.inf)
    e_s_place = {}          # placement index -> (F, R) steady e_s
    family_used = None
    for f in range(nF):
        for r in range(nR):
            if not complete[f, r]:
                continue
            run = {"factor": _jsonable(fvals[f]), "replicate": int(reps[r]), "run_dir": str(run_dirs[f, r]),
                   "steady": {}}
            for q in ("volumetric_strain", "void_ratio", "e_s", "stress_ratio"):
                if q in grids:
                    s = _steady(grids[q][f, r], eps, min_frames)
                    run["steady"][q] = s
                    if s is not None and q in per:
                        per[q][f, r] = s["mean"]
                        per[q + "_sem"][f, r] = s["sem"]
            valid = np.isfinite(grids["volumetric_strain"][f, r]) if "volumetric_strain" in grids else None
            if valid is not None and valid.any():
                per["strain_end"][f, r] = eps[np.flatnonzero(valid)[-1]]
            # friction and dilatancy angles of the run
            if "stress_ratio" in grids and "volumetric_strain" in grids:
                ratio = grids["stress_ratio"][f, r]
                if np.isfinite(ratio).any() and np.nanmax(ratio) >= 1.0:
                    k = int(np.nanargmax(ratio))
                    phi = st.friction_angle(ratio[k])
                    rate = st.dilation_rate(grids["volumetric_strain"][f, r], eps, window=dilation_window)
                    rmin = float(np.nanmin(rate)) if np.isfinite(rate).any() else float("nan")
                    # r >= 1: the specimen contracts faster than it shortens (lateral
                    # compression too, e.g. a short run still settling): no dilatancy angle
                    psi = st.dilatancy_angle(rmin) if np.isfinite(rmin) and rmin < 1.0 else float("nan")
                    run["angles"] = {"peak_stress_ratio": float(ratio[k]), "peak_axial_strain": float(eps[k]),
                                     "friction_angle": phi, "max_dilation_rate": rmin,
                                     "max_dilation_axial_strain": float(eps[int(np.nanargmin(rate))])
                                     if np.isfinite(rmin) else float("nan"),
                                     "dilatancy_angle": psi,
                                     "mohr_coulomb": 45 + phi / 2, "roscoe": 45 + psi / 2,
                                     "arthur": 45 + (phi + psi) / 4}
                    per["phi"][f, r], per["psi"][f, r] = phi, psi
                    for t in ("mohr_coulomb", "roscoe", "arthur"):
                        per[t][f, r] = run["angles"][t]
            # bands: the active bands' mean inclination and width per frame
            if band_incl is not None:
                sel = np.isfinite(band_incl[f, r])
                if detected is not None:
                    sel &= detected[f, r]
                if active is not None and active[f, r].any():
                    sel &= active[f, r][None, :]
                for name, arr, fold in (("inclination", band_incl, True), ("width_d", band_width, False)):
                    if arr is None:
                        continue
                    v = _fold(arr[f, r]) if fold else arr[f, r]
                    with np.errstate(invalid="ignore"):
                        series = np.where(sel.any(axis=1), np.nansum(np.where(sel, v, 0.0), axis=1) /
                                          np.maximum(sel.sum(axis=1), 1), np.nan)
                    s = _steady(series, eps, min_frames, skip_gaps=True)
                    run["steady"]["band_" + name] = s
                    if s is not None:
                        per[name][f, r], per[name + "_sem"][f, r] = s["mean"], s["sem"]
                    # at formation: the tracked frames within FORMATION_WINDOW of the formation
                    formed = np.isfinite(series) & (eps >= formed_at[f, r])
                    if formed.any():
                        e0 = eps[np.flatnonzero(formed)[0]]
                        per[name + "_formed"][f, r] = np.mean(series[formed & (eps <= e0 + FORMATION_WINDOW)])
                run["active_bands"] = ([str(b) for b, a in zip(ds["band"].values, active[f, r]) if a]
                                       if active is not None else None)
            # local shear (Fig. 9)
            if "gamma_s" in grids:
                gs = np.abs(grids["gamma_s"][f, r])
                ok = np.flatnonzero(np.isfinite(gs))
                if ok.size:
                    per["gamma_s_end"][f, r] = gs[ok[-1]]
                    es = run["steady"].get("e_s")
                    if es is not None:
                        per["e_s_start_strain"][f, r] = es["start_strain"]
                        per["gamma_s_at_e_s_start"][f, r] = gs[es["start"]]
                    run["local_shear"] = {"gamma_s_end": float(gs[ok[-1]]), "axial_strain_end": float(eps[ok[-1]]),
                                          "ratio": float(gs[ok[-1]] / eps[ok[-1]]) if eps[ok[-1]] > 0 else None}
            # the e_s systematics over the placement family
            fam = (placements or {}).get(str(run_dirs[f, r]))
            if fam is None:
                run["e_s_placements"] = {"error": "not re-analysed (no placement family given)"}
            elif "error" in fam:
                run["e_s_placements"] = {"error": fam["error"]}
            else:
                means = []
                for i, p in enumerate(fam["placements"]):
                    if "error" in p:
                        means.append({"options": p["options"], "error": p["error"]})
                        continue
                    x = np.asarray(p["e_s"], dtype=np.float64)
                    pe = np.asarray(p["axial_strain"], dtype=np.float64)
                    s = _steady(x, pe, min_frames)
                    m = s["mean"] if s is not None else float("nan")
                    means.append({"options": p["options"], "mean": m, "sem": s["sem"] if s else float("nan"),
                                  "start_strain": s["start_strain"] if s else float("nan"),
                                  "steady": s["steady"] if s else False,
                                  "union_particles": p.get("union_particles")})
                    e_s_place.setdefault(i, np.full((nF, nR), np.nan))[f, r] = m
                family_used = [p["options"] for p in fam["placements"]]
                vals = np.array([m.get("mean", np.nan) for m in means], dtype=np.float64)
                vals = vals[np.isfinite(vals)]
                sys = {"placements": means, "n": int(vals.size)}
                if vals.size >= 2:
                    width = float(vals.max() - vals.min())
                    sys.update(range=width, half_range=width / 2, sd=float(np.std(vals, ddof=1)))
                    per["e_s_sys"][f, r] = sys["half_range"]
                run["e_s_placements"] = sys
            runs.append(run)

    used = int(complete.sum())
    specimens = specimen_fitness(ds)
    boundary = boundary_fitness(ds)
    report = {
        "experiment": str(ds.attrs.get("experiment", "")), "factor": factor, "factor_values": _jsonable(fvals),
        "replicates": int(nR), "members_total": int(nF * nR), "members_used": used,
        "members_left_out": [{"factor": _jsonable(fvals[f]), "replicate": int(reps[r])}
                             for f in range(nF) for r in range(nR) if not complete[f, r]],
        "design": "blocks: replicate r of every factor value from one deposit" if blocked
                  else "independent groups",
        "missing_variables": missing,
        "settings": {"margin": margin, "alpha": alpha, "min_frames": min_frames,
                     "dilation_window": dilation_window,
                     "steady_state": "pymbar.timeseries.detect_equilibration (fast=False) over the last finite "
                                     "segment; MSER-5 beside it; mean's error sd sqrt(g/n), g from "
                                     "pymbar.timeseries.statistical_inefficiency",
                     "placement_family": family_used if family_used is not None else PLACEMENT_FAMILY,
                     "paper": {k: list(v) if isinstance(v, tuple) else v for k, v in PAPER.items()}},
        "runs": runs,
        "specimens": specimens,
        "boundary": boundary,
    }

    # ---------------------------------------------------------------- 2. global across the factor
    x_trend = np.log10(fvals.astype(np.float64)) if factor == "size" else fvals.astype(np.float64)
    glob = {}
    for q in GLOBAL_QUANTITIES:
        if q not in grids:
            continue
        rows = _per_factor(per[q], fallback_se=per[q + "_sem"])
        for row, v in zip(rows, fvals):
            row["factor"] = _jsonable(v)
        xs = np.broadcast_to(x_trend[:, None], per[q].shape)
        glob[q] = {"per_factor": rows, **_spread(rows),
                   "order_ascending": [_jsonable(fvals[i]) for i in np.argsort([r["mean"] for r in rows])
                                       if np.isfinite(rows[i]["mean"])],
                   "trend": dict(st.trend(xs, per[q]),
                                 regressor="log10(size)" if factor == "size" else "delta (deg)"),
                   "anova": st.factor_anova(per[q], blocked=blocked)}
    report["global"] = glob

    # ---------------------------------------------------------------- 3. split of the curves
    if "volumetric_strain" in grids:
        curves = np.where(complete[:, :, None], grids["volumetric_strain"], np.nan)
        n_rep = complete.sum(axis=1)
        if nF >= 2 and np.all(n_rep >= 2):
            sp = st.split_strain(curves, eps, alpha=alpha, blocked=blocked,
                                 min_strain=eps[1] if eps.size > 1 else 0.0)
            sp["p"] = _jsonable(sp["p"])
            sp["F"] = _jsonable(sp["F"])
            sp["axial_strain"] = _jsonable(eps)
            report["split"] = sp
        else:
            report["split"] = {"split_strain": float("nan"),
                               "error": f"needs >= 2 complete replicates per {factor} value, got {n_rep.tolist()}"}

    # ---------------------------------------------------------------- 4. band void ratio
    if "e_s" in grids:
        rows = _per_factor(per["e_s"], fallback_se=per["e_s_sem"])
        for f, row in enumerate(rows):
            row["factor"] = _jsonable(fvals[f])
            row["stat_sem_runs"] = _jsonable(per["e_s_sem"][f][np.isfinite(per["e_s_sem"][f])])
            row["sys_half_range_runs"] = _jsonable(per["e_s_sys"][f][np.isfinite(per["e_s_sys"][f])])
            sysf = per["e_s_sys"][f][np.isfinite(per["e_s_sys"][f])]
            row["sys"] = float(np.mean(sysf)) if sysf.size else float("nan")
        band = {"per_factor": rows, **_spread(rows)}
        band["pairs"] = _tost_pairs(per["e_s"], per["e_s_sem"], per["e_s_sys"], fvals, margin, alpha, blocked)
        band.update(_replicates_needed(per["e_s"], margin, alpha, blocked))
        band["all_equivalent"] = bool(band["pairs"]) and all(p["equivalent"] for p in band["pairs"])
        band["anova"] = st.factor_anova(per["e_s"], blocked=blocked)
        band["by_placement"] = []
        for i in sorted(e_s_place):
            pairs = _tost_pairs(e_s_place[i], None, None, fvals, margin, alpha, blocked)
            band["by_placement"].append({
                "options": family_used[i] if family_used else None,
                "means": [float(np.nanmean(e_s_place[i][f])) if np.isfinite(e_s_place[i][f]).any() else None
                          for f in range(nF)],
                "pairs": pairs, "all_equivalent": all(p["equivalent"] for p in pairs) if pairs else None})
        if band["by_placement"]:
            band["equivalent_at_placements"] = int(sum(bool(b["all_equivalent"]) for b in band["by_placement"]))
        if "void_ratio" in glob:
            band["global_void_ratio_spread"] = glob["void_ratio"]["spread"]
            band["global_void_ratio_spread_se"] = glob["void_ratio"]["spread_se"]
        report["band_void_ratio"] = band

    # ---------------------------------------------------------------- 5. band geometry and local shear
    if band_incl is not None:
        geo = []
        for f in range(nF):
            row = {"factor": _jsonable(fvals[f])}
            for k in ("inclination", "width_d", "inclination_formed", "width_d_formed", "phi", "psi",
                      "mohr_coulomb", "roscoe", "arthur"):
                v = per[k][f][np.isfinite(per[k][f])]
                row[k] = float(v.mean()) if v.size else float("nan")
                row[k + "_se"] = float(np.std(v, ddof=1) / math.sqrt(v.size)) if v.size >= 2 else float("nan")
                row[k + "_n"] = int(v.size)
            if np.isfinite(row["inclination"]):
                diffs = {t: row["inclination"] - row[t] for t in ("mohr_coulomb", "roscoe", "arthur")
                         if np.isfinite(row[t])}
                row["difference"] = diffs
                row["closest"] = min(diffs, key=lambda t: abs(diffs[t])) if diffs else None
            if np.isfinite(row["inclination_formed"]):
                diffs = {t: row["inclination_formed"] - row[t] for t in ("mohr_coulomb", "roscoe", "arthur")
                         if np.isfinite(row[t])}
                row["difference_formed"] = diffs
                row["closest_formed"] = min(diffs, key=lambda t: abs(diffs[t])) if diffs else None
            geo.append(row)
        report["bands"] = {"per_factor": geo,
                           "inclination_trend": dict(st.trend(np.broadcast_to(x_trend[:, None], (nF, nR)),
                                                              per["inclination"]))}
    if "gamma_s" in grids:
        rows = _per_factor(per["gamma_s_end"])
        for f, row in enumerate(rows):
            row["factor"] = _jsonable(fvals[f])
            v = per["strain_end"][f][np.isfinite(per["strain_end"][f])]
            row["axial_strain_end"] = float(v.mean()) if v.size else float("nan")
            g0 = per["gamma_s_at_e_s_start"][f][np.isfinite(per["gamma_s_at_e_s_start"][f])]
            row["gamma_s_at_e_s_start"] = float(g0.mean()) if g0.size else float("nan")
            row["ratio"] = row["mean"] / row["axial_strain_end"] if row["axial_strain_end"] > 0 else float("nan")
        means = np.array([r["mean"] for r in rows])
        report["local_shear"] = {
            "per_factor": rows,
            "range": [float(np.nanmin(means)), float(np.nanmax(means))] if np.isfinite(means).any() else None,
            "largest_at": _jsonable(fvals[int(np.nanargmax(means))]) if np.isfinite(means).any() else None,
            "smallest_at": _jsonable(fvals[int(np.nanargmin(means))]) if np.isfinite(means).any() else None,
            "anova": st.factor_anova(per["gamma_s_end"], blocked=blocked)}

    report["claims"] = _claims(report, factor, alpha)
    return _jsonable(report)


def _replicates_needed(values, margin, alpha, blocked, power: float = 0.8) -> dict:
    """Replicates per factor value a TOST at +-margin needs, from the replicates' own scatter.

    The scatter is the pooled within-group sd (blocks: the sd of the residuals of the
    two-way fit, i.e. of the paired differences / sqrt 2); for a true difference of
    zero, n = 2 (z_{1-alpha} + z_{1-(1-power)/2})^2 sd^2 / margin^2 (normal
    approximation; t quantiles make it a little larger).
    """
    from scipy.stats import norm

    v = np.asarray(values, dtype=np.float64)
    if blocked:
        v = v[:, np.all(np.isfinite(v), axis=0)]
        k, r = v.shape
        if k < 2 or r < 2:
            return {"replicate_sd": float("nan"), "replicates_needed": None}
        res = v - v.mean(axis=1, keepdims=True) - v.mean(axis=0, keepdims=True) + v.mean()
        sd = math.sqrt(np.sum(res ** 2) / ((k - 1) * (r - 1)))
    else:
        groups = [g[np.isfinite(g)] for g in v]
        dof = sum(g.size - 1 for g in groups if g.size > 1)
        if dof < 1:
            return {"replicate_sd": float("nan"), "replicates_needed": None}
        sd = math.sqrt(sum(np.sum((g - g.mean()) ** 2) for g in groups if g.size > 1) / dof)
    z = norm.ppf(1 - alpha) + norm.ppf(1 - (1 - power) / 2)
    return {"replicate_sd": float(sd), "replicates_needed": int(math.ceil(2 * z ** 2 * sd ** 2 / margin ** 2)),
            "replicates_needed_power": power}


def _tost_pairs(values, sem, sys, fvals, margin, alpha, blocked) -> list[dict]:
    """TOST for every pair of factor values: replicates if >= 2 per group, else per-run errors (z-TOST)."""
    out = []
    nF = values.shape[0]
    for i in range(nF):
        for j in range(i + 1, nF):
            a, b = values[i], values[j]
            na, nb = np.isfinite(a).sum(), np.isfinite(b).sum()
            if na >= 2 and nb >= 2:
                paired = blocked and np.sum(np.isfinite(a) & np.isfinite(b)) >= 2
                res = st.tost(a, b, margin, paired=paired, alpha=alpha)
            elif na >= 1 and nb >= 1 and sem is not None:
                def total(k, vals):
                    s = sem[k][np.isfinite(vals)][0]
                    y = sys[k][np.isfinite(vals)][0] if sys is not None else np.nan
                    return math.hypot(s, y) if np.isfinite(y) else s
                res = st.tost_z(a[np.isfinite(a)][0], total(i, a), b[np.isfinite(b)][0], total(j, b),
                                margin, alpha)
            else:
                continue
            # the smallest margin these data would call equivalent
            res.update(a=_jsonable(fvals[i]), b=_jsonable(fvals[j]),
                       margin_needed=float(max(abs(res["ci"][0]), abs(res["ci"][1]))))
            out.append(res)
    return out


def _fmtp(x, spec=".3f"):
    return "n/a" if x is None or (isinstance(x, float) and not np.isfinite(x)) else format(x, spec)


def specimen_fitness(ds) -> dict:
    """Per specimen: its bedding angle, fabric intensity and initial void ratio against
    :data:`SPECIMEN_CRITERIA`, and how many meet each.

    The nominal delta is the factor value (bedding sweep) or the dataset's ``delta``
    attribute (size effect; 0 when absent). Members without the specimen's values
    (``delta_measured``, ``anisotropy``, ``initial_void_ratio``: NaN) are not counted.
    """
    c = SPECIMEN_CRITERIA
    factor = factor_name(ds)
    fvals = np.asarray(ds[factor].values)
    reps = np.asarray(ds["replicate"].values)

    def grid(name):
        if name not in ds:
            return np.full((fvals.size, reps.size), np.nan)
        return np.asarray(ds[name].transpose(factor, "replicate").values, dtype=np.float64)

    # e0 on the definition the experiment consolidated to (plan attrs; outline when absent)
    definition = check_choice("attribute void_ratio_definition",
                              ds.attrs.get("void_ratio_definition", "outline"),
                              VOID_RATIO_DEFINITIONS, error=MeasureError)
    e0_outline, e0_interior = grid("initial_void_ratio"), grid("initial_void_ratio_interior")
    e0 = e0_interior if definition == "interior" else e0_outline
    measured, aniso = grid("delta_measured"), grid("anisotropy")
    aniso_cut, cuts, size = grid("anisotropy_trimmed"), grid("bedding_cuts"), grid("n_particles")
    # where a deviation comes from: the cut (before consolidation) and the turn's correction
    trimmed, correction = grid("delta_trimmed"), grid("bedding_correction")
    nominal = (np.broadcast_to(fvals.astype(np.float64)[:, None], measured.shape) if factor == "delta"
               else np.full(measured.shape, float(ds.attrs.get("delta", 0.0))))
    def off(direction):                       # deg from the nominal delta, in [-90, 90)
        return (direction - nominal + 90.0) % 180.0 - 90.0

    deviation, trimmed_deviation = off(measured), off(trimmed)
    median = float(np.nanmedian(aniso)) if np.isfinite(aniso).any() else float("nan")
    relative, kept = aniso / median - 1.0, aniso / aniso_cut - 1.0
    # an N-particle sample of one fabric of intensity a scatters by ~sqrt((1/2 - a^2) / N) in a
    # (the variance of cos 2 theta, its cos 4 theta term neglected): what cuts of a few hundred
    # pentagons differ by even when the deposit is uniform
    # (mixed sizes: the mean of 1/N, the variance of a specimen drawn at random among them)
    inverse_n = 1.0 / size[size > 0]                     # members with a size (NaN, -1 left out)
    sampling_sd = float(np.sqrt(max(0.5 - median ** 2, 0.0) * inverse_n.mean())) / median \
        if inverse_n.size and median > 0 else float("nan")
    rows = []
    for f in range(fvals.size):
        for r in range(reps.size):
            rows.append({"factor": _jsonable(fvals[f]), "replicate": int(reps[r]),
                         "delta_nominal": float(nominal[f, r]), "delta_measured": float(measured[f, r]),
                         "delta_deviation": float(deviation[f, r]),
                         "trimmed_deviation": float(trimmed_deviation[f, r]),
                         "bedding_correction": float(correction[f, r]),
                         "anisotropy": float(aniso[f, r]),
                         "anisotropy_relative": float(relative[f, r]),
                         "anisotropy_trimmed": float(aniso_cut[f, r]),
                         "anisotropy_kept": float(kept[f, r]),
                         "bedding_cuts": int(cuts[f, r]) if cuts[f, r] >= 1 else None,
                         "initial_void_ratio": float(e0[f, r]),
                         "initial_void_ratio_outline": float(e0_outline[f, r]),
                         "initial_void_ratio_interior": float(e0_interior[f, r]),
                         "delta_ok": bool(abs(deviation[f, r]) <= c["delta_tolerance"]),
                         "anisotropy_ok": bool(abs(relative[f, r]) <= c["anisotropy_tolerance"]),
                         "anisotropy_kept_ok": bool(abs(kept[f, r]) <= c["anisotropy_tolerance"]),
                         "void_ratio_ok": bool(abs(e0[f, r] - c["initial_void_ratio"])
                                               <= c["void_ratio_tolerance"])})
    have = {k: [x for x in rows if np.isfinite(x[v])] for k, v in
            (("delta_ok", "delta_deviation"), ("anisotropy_ok", "anisotropy_relative"),
             ("anisotropy_kept_ok", "anisotropy_kept"), ("void_ratio_ok", "initial_void_ratio"))}
    summary = {k: {"n": len(v), "met": sum(x[k] for x in v)} for k, v in have.items()}
    finite = lambda a: a[np.isfinite(a)]                                          # noqa: E731
    spread = float(np.nanstd(relative, ddof=1)) if np.isfinite(relative).sum() > 1 else float("nan")
    return {"criteria": dict(c), "rows": rows, "summary": summary, "anisotropy_median": median,
            "anisotropy_relative_sd": spread, "anisotropy_sampling_sd": sampling_sd,
            "largest_delta_deviation": float(np.max(np.abs(finite(deviation)))) if finite(deviation).size
            else float("nan"),
            "void_ratio_definition": definition,
            **{f"initial_void_ratio{suffix}_range": [float(finite(a).min()), float(finite(a).max())]
               if finite(a).size else [float("nan")] * 2
               for suffix, a in (("", e0), ("_outline", e0_outline), ("_interior", e0_interior))}}


def _finite_mean(x) -> float:
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(np.mean(x)) if x.size else float("nan")


def boundary_fitness(ds) -> dict:
    """Per run: how well the membrane held sigma3 and how the platen stress agrees with the
    Love-Weber stress, against :data:`BOUNDARY_CRITERIA`; and how many runs meet each.

    ``sigma3_rms``: RMS over the test of sigma3_membrane / sigma3_boundary - 1 (the pressure),
    what the membrane holds. The specimen's average lateral stress (all forces,
    ``sigma3_love_weber_all``) also carries the platens' friction: ``sigma3_average_rms`` is its
    RMS about the pressure and ``platen_share`` the mean of (sigma3_boundary_virial -
    sigma3_membrane) / pressure, the lateral stress the rough platens add. ``sigma1_agreement``
    and ``sigma3_agreement``: the means over the steady frames of (Love-Weber - boundary) /
    boundary, global.nc's variables of those names. Two means over the steady frames split the
    sigma1 difference: ``membrane_share``, the boundary virial's sigma1 (platens and membrane,
    ``sigma1_boundary_virial``) over the platen stress - 1, i.e. the vertical load the membrane
    carries on a bulged outline, which the platen stress leaves out; and ``virial_agreement``,
    sigma1_love_weber_all over that virial - 1, which only the particles' inertia separates (the
    numerics' check). ``surface_voids``: void_ratio - void_ratio_interior at the first frame, how
    much looser the outline's region is than the specimen without the surface voids the membrane
    bridges (it does not enter them); taken before shearing, since later the bands, which cross
    the interior, dilate it. Quantities whose variables a dataset lacks are NaN and not counted.
    """
    c = BOUNDARY_CRITERIA
    factor = factor_name(ds)
    fvals = np.asarray(ds[factor].values)
    reps = np.asarray(ds["replicate"].values)
    need = ("sigma3_love_weber", "sigma3_boundary", "sigma1_agreement", "sigma3_agreement")
    eps = np.asarray(ds["axial_strain"].values, dtype=np.float64)
    rows = []
    for f in range(fvals.size):
        for r in range(reps.size):
            row = {"factor": _jsonable(fvals[f]), "replicate": int(reps[r]), "frames": 0,
                   **dict.fromkeys(("sigma3_rms", "sigma3_average_rms", "platen_share", "sigma1_agreement",
                                    "sigma3_agreement", "membrane_share", "virial_agreement",
                                    "surface_voids"), float("nan"))}
            if all(v in ds for v in need):
                pick = {factor: ds[factor].values[f], "replicate": reps[r]}

                def var(name):
                    return np.asarray(ds[name].sel(pick).values, dtype=np.float64) if name in ds \
                        else np.full(eps.shape, np.nan)

                lw, applied, a1, a3 = (var(v) for v in need)
                ok = np.isfinite(lw) & np.isfinite(applied) & (applied > 0)
                ok[:1] = False
                if ok.sum() >= 2:
                    steady = ok & (eps >= c["steady_from"] * float(eps[ok].max()))
                    membrane, average, virial3 = (var(v)[ok] / applied[ok] for v in
                                                  ("sigma3_membrane", "sigma3_love_weber_all",
                                                   "sigma3_boundary_virial"))
                    row.update(sigma3_rms=_rms(membrane - 1.0), sigma3_average_rms=_rms(average - 1.0),
                               platen_share=_finite_mean(virial3 - membrane),
                               frames=int(ok.sum()), steady_frames=int(steady.sum()),
                               sigma1_agreement=_finite_mean(a1[steady]),
                               sigma3_agreement=_finite_mean(a3[steady]),
                               surface_voids=float((var("void_ratio") - var("void_ratio_interior"))[0]))
                    if all(v in ds for v in VIRIAL_VARIABLES):
                        platen, virial, lw_all = (np.asarray(ds[v].sel(pick).values, dtype=np.float64)[steady]
                                                  for v in VIRIAL_VARIABLES)
                        with np.errstate(divide="ignore", invalid="ignore"):
                            row.update(membrane_share=_finite_mean(virial / platen - 1.0),
                                       virial_agreement=_finite_mean(lw_all / virial - 1.0))
            row["sigma3_ok"] = bool(row["sigma3_rms"] <= c["sigma3_rms"])
            row["sigma1_ok"] = bool(abs(row["sigma1_agreement"]) <= c["sigma1_agreement"])
            row["virial_ok"] = bool(abs(row["virial_agreement"]) <= c["sigma1_agreement"])
            rows.append(row)
    summary = {k: {"n": int(sum(np.isfinite(x[v]) for x in rows)),
                   "met": int(sum(x[k] for x in rows if np.isfinite(x[v])))}
               for k, v in (("sigma3_ok", "sigma3_rms"), ("sigma1_ok", "sigma1_agreement"),
                            ("virial_ok", "virial_agreement"))}

    def span(key):
        v = np.array([x[key] for x in rows], dtype=np.float64)
        v = v[np.isfinite(v)]
        return [float(v.min()), float(v.max())] if v.size else [float("nan")] * 2

    return {"criteria": dict(c), "rows": rows, "summary": summary, "sigma3_rms_range": span("sigma3_rms"),
            "sigma1_agreement_range": span("sigma1_agreement"),
            "sigma3_agreement_range": span("sigma3_agreement"),
            "membrane_share_range": span("membrane_share"), "virial_agreement_range": span("virial_agreement"),
            "sigma3_average_rms_range": span("sigma3_average_rms"), "platen_share_range": span("platen_share"),
            "surface_voids_range": span("surface_voids")}


def _rms(x) -> float:
    """Root mean square of the finite values of x; NaN when there are none."""
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def _count_verdict(counts: dict) -> str:
    """The verdict of "every member meets it" from {"n": judged, "met": meeting}."""
    n, met = counts["n"], counts["met"]
    return "inconclusive (not recorded)" if not n else "holds" if met == n else \
        f"does not hold ({n - met} of {n} outside)"


def _claims(rep, factor, alpha) -> list[dict]:
    """The paper's claims with a verdict each: holds, does not hold, or inconclusive."""
    out = []
    sp = rep.get("specimens")
    if sp is not None:
        c, sm = sp["criteria"], sp["summary"]

        def verdict(key):
            return _count_verdict(sm[key])

        out.append({"claim": f"Every specimen carries its bedding angle within {c['delta_tolerance']:g} deg "
                             "after consolidation", "verdict": verdict("delta_ok"),
                    "evidence": f"largest |measured - nominal| {_fmtp(sp['largest_delta_deviation'], '.2f')} deg "
                                f"over {sm['delta_ok']['n']} specimens"})
        kept = [x["anisotropy_kept"] for x in sp["rows"] if np.isfinite(x["anisotropy_kept"])]
        out.append({"claim": f"Consolidation keeps every specimen's fabric intensity (anisotropy "
                             f"within {c['anisotropy_tolerance']:.0%} of its cut's)",
                    "verdict": verdict("anisotropy_kept_ok"),
                    "evidence": (f"change in consolidation {min(kept):+.1%} to {max(kept):+.1%}"
                                 if kept else "no trimmed anisotropy in the dataset")})
        out.append({"claim": f"Every specimen has one fabric intensity (anisotropy within "
                             f"{c['anisotropy_tolerance']:.0%} of the median)", "verdict": verdict("anisotropy_ok"),
                    "evidence": f"median {_fmtp(sp['anisotropy_median'], '.3f')}, sd across specimens "
                                f"{_fmtp(sp['anisotropy_relative_sd'], '.1%')} of it, against "
                                f"{_fmtp(sp['anisotropy_sampling_sd'], '.1%')} expected between samples "
                                f"of its size from one fabric; relative "
                                + ", ".join(_fmtp(x['anisotropy_relative'], '+.1%') for x in sp['rows'])})
        out.append({"claim": f"Every specimen starts at the paper's e0 = {c['initial_void_ratio']:g} "
                             f"+- {c['void_ratio_tolerance']:g}", "verdict": verdict("void_ratio_ok"),
                    "evidence": f"initial void ratio on the {sp['void_ratio_definition']} "
                                f"definition (global.nc, first frame) "
                                f"{_fmtp(sp['initial_void_ratio_range'][0], '.4f')}-"
                                f"{_fmtp(sp['initial_void_ratio_range'][1], '.4f')}; outline "
                                f"{_fmtp(sp['initial_void_ratio_outline_range'][0], '.4f')}-"
                                f"{_fmtp(sp['initial_void_ratio_outline_range'][1], '.4f')}, "
                                f"interior "
                                f"{_fmtp(sp['initial_void_ratio_interior_range'][0], '.4f')}-"
                                f"{_fmtp(sp['initial_void_ratio_interior_range'][1], '.4f')}"})
    bd = rep.get("boundary")
    if bd is not None:
        c, sm = bd["criteria"], bd["summary"]

        def held(key):
            return _count_verdict(sm[key])

        out.append({"claim": f"The membrane holds sigma3 within {c['sigma3_rms']:.0%} RMS over every test",
                    "verdict": held("sigma3_ok"),
                    "evidence": "RMS of the membrane loads' sigma3 / pressure - 1: "
                                f"{_fmtp(bd['sigma3_rms_range'][0], '.2%')}-{_fmtp(bd['sigma3_rms_range'][1], '.2%')}; "
                                "the specimen's average sigma3 (all forces) scatters by "
                                f"{_fmtp(bd['sigma3_average_rms_range'][0], '.2%')}-"
                                f"{_fmtp(bd['sigma3_average_rms_range'][1], '.2%')} RMS about it, the platens' "
                                f"friction adding {_fmtp(bd['platen_share_range'][0], '+.2%')} to "
                                f"{_fmtp(bd['platen_share_range'][1], '+.2%')} on average"})
        out.append({"claim": f"Platen and Love-Weber sigma1 agree within {c['sigma1_agreement']:.0%} in the "
                             "steady state", "verdict": held("sigma1_ok"),
                    "evidence": f"mean (Love-Weber - platen) / platen from {c['steady_from']:g} x the last "
                                f"strain: {_fmtp(bd['sigma1_agreement_range'][0], '+.2%')} to "
                                f"{_fmtp(bd['sigma1_agreement_range'][1], '+.2%')} (sigma3: "
                                f"{_fmtp(bd['sigma3_agreement_range'][0], '+.2%')} to "
                                f"{_fmtp(bd['sigma3_agreement_range'][1], '+.2%')}); of it the membrane's "
                                f"vertical share on the bulged outline "
                                f"{_fmtp(bd['membrane_share_range'][0], '+.2%')} to "
                                f"{_fmtp(bd['membrane_share_range'][1], '+.2%')} (next claim)"})
        # what the platen criterion stands for once the membrane's share is counted: the load on
        # the whole boundary against the specimen's average stress (docs/experiments.md)
        out.append({"claim": f"The boundary's load (platens and membrane) and the Love-Weber sigma1 "
                             f"agree within {c['sigma1_agreement']:.0%} in the steady state",
                    "verdict": held("virial_ok"),
                    "evidence": f"mean Love-Weber sigma1 (all forces) / boundary virial - 1 from "
                                f"{c['steady_from']:g} x the last strain: "
                                f"{_fmtp(bd['virial_agreement_range'][0], '+.2%')} to "
                                f"{_fmtp(bd['virial_agreement_range'][1], '+.2%')}"})
    g = rep.get("global", {})
    fv = rep["factor_values"]
    if "volumetric_strain" in g:
        tr = g["volumetric_strain"]["trend"]
        if factor == "size":
            # compression positive: smaller specimens dilate more -> eps_v rises with size
            claim = "Smaller specimens dilate more: the steady volumetric strain rises with log10(size)"
            if not np.isfinite(tr["slope"]):
                v = "inconclusive"
            elif tr["slope"] > 0 and tr["p"] / 2 < alpha:
                v = "holds"
            elif tr["slope"] < 0 and tr["p"] / 2 < alpha:
                v = "does not hold (the opposite ordering is significant)"
            else:
                v = "inconclusive (no significant trend)"
            ev = (f"slope {_fmtp(tr['slope'], '.4g')} +- {_fmtp(tr['slope_se'], '.2g')} per decade "
                  f"(two-sided p {_fmtp(tr['p'], '.3g')}, n {tr['n']}); ascending order of the means "
                  f"{g['volumetric_strain']['order_ascending']}")
            out.append({"claim": claim, "verdict": v, "evidence": ev})
        else:
            claim = f"The steady volumetric strain depends on delta; delta 0 and 15 dilate most"
            an = g["volumetric_strain"]["anova"]
            order = g["volumetric_strain"]["order_ascending"]
            paper = {float(x) for x in fv} & set(PAPER["most_dilative_delta"])
            top = {float(x) for x in order[:len(paper)]}
            if not np.isfinite(an["p"]) or not paper:
                v = "inconclusive" + ("" if paper else " (neither delta 0 nor 15 tested)")
            elif an["p"] >= alpha:
                v = "does not hold (no significant dependence on delta)"
            elif top == paper:
                v = "holds"
            else:
                v = f"partly: depends on delta, but the most dilative are {order[:len(paper)]}"
            out.append({"claim": claim, "verdict": v,
                        "evidence": f"F-test p {_fmtp(an['p'], '.3g')} ({an['design']}); "
                                    f"most dilative first: {order}"})
    sp = rep.get("split")
    if factor == "size" and sp is not None:
        s = sp.get("split_strain", float("nan"))
        lo, hi = PAPER["split_tolerance"]
        if s is None or not np.isfinite(s):
            v = "inconclusive (no persistent split detected" + (f": {sp['error']})" if "error" in sp else ")")
        elif lo <= s <= hi:
            v = "holds"
        else:
            v = "does not hold"
        out.append({"claim": f"The global volumetric-strain curves of the sizes split at ~4 % axial strain "
                             f"(stated tolerance {lo:.0%}-{hi:.0%})", "verdict": v,
                    "evidence": f"split at {_fmtp(s, '.4f')} (first p < alpha at "
                                f"{_fmtp(sp.get('first_significant_strain'), '.4f')}); {sp.get('test', '')}"})
    b = rep.get("band_void_ratio")
    if b is not None:
        pairs = b["pairs"]
        n_eq = sum(p["equivalent"] for p in pairs)
        if not pairs:
            v = "inconclusive (too few runs)"
        elif b["all_equivalent"]:
            v = "holds at the default placement"
            if "equivalent_at_placements" in b:
                v += f"; at {b['equivalent_at_placements']} of {len(b['by_placement'])} placements of the family"
        else:
            v = ("not shown (equivalence within the margin not demonstrated for "
                 f"{len(pairs) - n_eq} of {len(pairs)} pairs; not the same as a shown difference)")
        unsteady = [f"{r['factor']}/{r['replicate']}" for r in rep["runs"]
                    if (r["steady"].get("e_s") or {}).get("steady") is False]
        no_sys = sum("error" in r.get("e_s_placements", {}) for r in rep["runs"])
        ev = ((f"e_s not steady (drift or too short) in {unsteady}; " if unsteady else "")
              + (f"placement systematics not measured for {no_sys} run(s); " if no_sys else "")
              + (f"replicate sd {b['replicate_sd']:.4f} (~{b['replicates_needed']} replicates per value needed); "
                 if b.get("replicates_needed") else "")
              + f"e_s spread across {factor} {_fmtp(b.get('spread'), '.4f')} +- {_fmtp(b.get('spread_se'), '.4f')}"
              f" vs global void ratio spread {_fmtp(b.get('global_void_ratio_spread'), '.4f')} +- "
              f"{_fmtp(b.get('global_void_ratio_spread_se'), '.4f')}; F-test of a difference p "
              f"{_fmtp(b['anova']['p'], '.3g')}")
        out.append({"claim": f"The steady band void ratio is the same for every {factor} "
                             f"(TOST at +-{rep['settings']['margin']})", "verdict": v, "evidence": ev})
        gs, bs = b.get("global_void_ratio_spread"), b.get("spread")
        gse, bse = b.get("global_void_ratio_spread_se"), b.get("spread_se")
        if gs is not None and bs is not None and np.isfinite(gs) and np.isfinite(bs):
            se = math.hypot(gse or 0.0, bse or 0.0)
            z = (gs - bs) / se if se > 0 else float("nan")
            v = ("holds" if np.isfinite(z) and z > 1.645 else
                 "does not hold" if np.isfinite(z) and z < -1.645 else "inconclusive")
            out.append({"claim": f"The band void ratio varies less across {factor} than the global void ratio",
                        "verdict": v,
                        "evidence": f"spreads {bs:.4f} (band) vs {gs:.4f} (global), z {_fmtp(z, '.2f')}"
                                                  " (one-sided 5 %: z > 1.645)"})
        means = [r["mean"] for r in b["per_factor"] if np.isfinite(r["mean"])]
        if means:
            out.append({"claim": "The band void ratio approaches ~0.30 (the paper's model)",
                        "verdict": "informational (a model-specific value)",
                        "evidence": f"steady e_s per {factor}: " + ", ".join(
                            f"{r['factor']}: {_fmtp(r['mean'], '.4f')} +- {_fmtp(r['se'], '.4f')} (stat)"
                            f" +- {_fmtp(r['sys'], '.4f')} (placement)" for r in b["per_factor"])})
    ls = rep.get("local_shear")
    if factor == "delta" and ls is not None and ls.get("range"):
        lo, hi = PAPER["gamma_s_range"]
        out.append({"claim": f"The final local shear differs across delta ({lo:.0%} at delta 60 to {hi:.0%} at "
                             "delta 0 at 24 % axial strain)",
                    "verdict": ("holds" if ls["anova"]["p"] is not None and np.isfinite(ls["anova"]["p"])
                                and ls["anova"]["p"] < alpha and float(ls["largest_at"]) == 0.0 else
                                "inconclusive" if ls["anova"]["p"] is None or not np.isfinite(ls["anova"]["p"])
                                else "partly" if ls["anova"]["p"] < alpha else "does not hold"),
                    "evidence": f"gamma_s at the end {ls['range'][0]:.3f}-{ls['range'][1]:.3f}, largest at delta "
                                f"{ls['largest_at']}, smallest at {ls['smallest_at']}; F-test p "
                                f"{_fmtp(ls['anova']['p'], '.3g')}"})
    return out


# --------------------------------------------------------------------------- Markdown

def markdown_report(rep: dict, title: str = "Validation") -> str:
    """The report as Markdown: claims first, then the tables behind them."""
    f = rep["factor"]
    L = [f"# {title}", "",
         f"Experiment `{rep['experiment']}`, factor `{f}` = {rep['factor_values']}, {rep['replicates']} replicate(s); "
         f"members used {rep['members_used']} of {rep['members_total']}"
         + (f" (left out, not complete: {rep['members_left_out']})" if rep["members_left_out"] else "")
         + f"; design: {rep['design']}.", ""]
    if rep["missing_variables"]:
        L += [f"Variables missing from the dataset (their parts are skipped): {rep['missing_variables']}.", ""]
    s = rep["settings"]
    L += ["## Claims", "", "| claim | verdict | evidence |", "|---|---|---|"]
    L += [f"| {c['claim']} | **{c['verdict']}** | {c['evidence']} |" for c in rep["claims"]]
    L += ["", "## Method", "",
          f"* Steady state: {s['steady_state']}; a window counts as steady with >= {s['min_frames']} frames and a "
          "linear drift within 2 standard errors (inflated by sqrt(g)). g underestimates the correlation when the "
          "window is not long against it (pymbar's caution): block averaging is in the JSON beside it.",
          f"* Across the factor: mean over replicates and its standard error (sd / sqrt(n)); with one replicate the "
          f"run's own error. Trend: least-squares slope on {'log10(size)' if f == 'size' else 'delta'}; F-test "
          f"({rep['design']}); level {s['alpha']}.",
          "* Split: F-test at every frame; the curves have split where p < alpha from that frame to the last "
          "frame all groups share (a persistent difference).",
          f"* Band void ratio: TOST at +-{s['margin']} (statsmodels ttost_ind, Welch; ttost_paired in blocks; "
          "z-TOST on per-run errors with one replicate); all pairs equivalent = the factor's values are "
          "equivalent (intersection-union: no multiplicity correction needed). Systematics: half the range of "
          f"the steady e_s over the mask placements {s['placement_family']}, re-analysed from each run folder.",
          "* Angles: phi from the peak stress ratio, sin phi = (R-1)/(R+1); psi from the largest dilation rate "
          f"r = d eps_v / d eps_a (Savitzky-Golay slope over {s['dilation_window']} axial strain), "
          "sin psi = -r/(2-r); Mohr-Coulomb 45+phi/2, Roscoe 45+psi/2, Arthur 45+(phi+psi)/4.", ""]

    def tab(title, q, fmt=".4f"):
        out = [f"### {title}", "", f"| {f} | n | mean | se | sd | se from |", "|---:|---:|---:|---:|---:|---|"]
        for r in q["per_factor"]:
            out.append(f"| {r['factor']} | {r['n']} | {_fmtp(r['mean'], fmt)} | {_fmtp(r['se'], '.2g')} | "
                       f"{_fmtp(r['sd'], '.2g')} | {r['se_from']} |")
        out += ["", f"Spread (largest - smallest mean) {_fmtp(q.get('spread'), fmt)} +- {_fmtp(q.get('spread_se'), fmt)}"
                + (f"; ascending order {q['order_ascending']}" if "order_ascending" in q else "")
                + (f"; trend slope {_fmtp(q['trend']['slope'], '.4g')} +- {_fmtp(q['trend']['slope_se'], '.2g')} "
                   f"(p {_fmtp(q['trend']['p'], '.3g')})" if "trend" in q else "")
                + (f"; F-test p {_fmtp(q['anova']['p'], '.3g')}" if "anova" in q else "") + ".", ""]
        return out

    L += ["## Global steady state", ""]
    for q, name in (("volumetric_strain", "Volumetric strain (compression +)"), ("void_ratio", "Void ratio")):
        if q in rep.get("global", {}):
            L += tab(name, rep["global"][q])
    if "split" in rep:
        sp = rep["split"]
        L += ["## Split of the global curves", "",
              f"Split at axial strain {_fmtp(sp.get('split_strain'), '.4f')} (paper ~{PAPER['split_strain']}); first "
              f"frame with p < alpha {_fmtp(sp.get('first_significant_strain'), '.4f')}; "
              + (sp.get("test", "") or sp.get("error", "")), ""]
    if "band_void_ratio" in rep:
        b = rep["band_void_ratio"]
        L += ["## Band void ratio e_s", ""]
        L += [f"| {f} | n | mean | se (replicates) | stat. error per run | placement half-range per run |",
              "|---:|---:|---:|---:|---|---|"]
        for r in b["per_factor"]:
            L.append(f"| {r['factor']} | {r['n']} | {_fmtp(r['mean'], '.4f')} | {_fmtp(r['se'], '.4f')} | "
                     f"{', '.join(_fmtp(x, '.4f') for x in r['stat_sem_runs'])} | "
                     f"{', '.join(_fmtp(x, '.4f') for x in r['sys_half_range_runs']) or 'not measured'} |")
        errs = [f"{r['factor']}/{r['replicate']}: {r['e_s_placements']['error']}" for r in rep["runs"]
                if "error" in r.get("e_s_placements", {})]
        if errs:
            L += ["", f"Placement systematics not measured for {len(errs)} of {len(rep['runs'])} runs: "
                  + "; ".join(errs[:5]) + (" ..." if len(errs) > 5 else "") + "."]
        L += ["", f"Spread {_fmtp(b.get('spread'), '.4f')} +- {_fmtp(b.get('spread_se'), '.4f')} against the global "
              f"void ratio's {_fmtp(b.get('global_void_ratio_spread'), '.4f')}.", "",
              (f"Replicate scatter of e_s (sd) {_fmtp(b.get('replicate_sd'), '.4f')}: a TOST at +-{s['margin']} "
               f"would need ~{b['replicates_needed']} replicates per {f} value for "
               f"{b.get('replicates_needed_power', 0.8):.0%} power at no true difference."
               if b.get("replicates_needed") is not None else
               "Replicate scatter of e_s: not estimated (too few steady e_s: in blocks, two replicates "
               f"steady at every {f} value are needed), nor the replicates a TOST would need."), "",
              "| a | b | difference | 90 % CI | TOST p | equivalent | smallest margin shown | test |",
              "|---:|---:|---:|---|---:|---|---:|---|"]
        for p in b["pairs"]:
            L.append(f"| {p['a']} | {p['b']} | {_fmtp(p['difference'], '+.4f')} | [{_fmtp(p['ci'][0], '+.4f')}, "
                     f"{_fmtp(p['ci'][1], '+.4f')}] | {_fmtp(p['p'], '.3g')} | {p['equivalent']} | "
                     f"{_fmtp(p.get('margin_needed'), '.4f')} | {p['test']} |")
        if b.get("by_placement"):
            L += ["", "By mask placement (each re-analysed; mean e_s per factor value, all pairs equivalent):", "",
                  f"| placement | " + " | ".join(str(v) for v in rep["factor_values"]) + " | all equivalent |",
                  "|---|" + "---:|" * len(rep["factor_values"]) + "---|"]
            for bp in b["by_placement"]:
                L.append(f"| {bp['options']} | " + " | ".join(_fmtp(m, '.4f') for m in bp["means"])
                         + f" | {_fmtp(bp['all_equivalent'], '')} |")
        L.append("")
    if "bands" in rep:
        L += ["## Band inclination and width", "",
              "Steady inclination (folded to 0-90 deg from sigma3) and width of the active bands, and at their "
              f"formation (the tracked frames within {FORMATION_WINDOW} axial strain after `formed_axial_strain`):", "",
              f"| {f} | inclination deg | Mohr-Coulomb | Roscoe | Arthur | closest | at formation | closest "
              "| phi | psi | width d | at formation |",
              "|---:|---:|---:|---:|---:|---|---:|---|---:|---:|---:|---:|"]
        for r in rep["bands"]["per_factor"]:
            L.append(f"| {r['factor']} | {_fmtp(r['inclination'], '.1f')} +- {_fmtp(r['inclination_se'], '.2g')} | "
                     f"{_fmtp(r['mohr_coulomb'], '.1f')} | {_fmtp(r['roscoe'], '.1f')} | {_fmtp(r['arthur'], '.1f')} | "
                     f"{r.get('closest')} | {_fmtp(r['inclination_formed'], '.1f')} | {r.get('closest_formed')} | "
                     f"{_fmtp(r['phi'], '.1f')} | {_fmtp(r['psi'], '.1f')} | "
                     f"{_fmtp(r['width_d'], '.2f')} +- {_fmtp(r['width_d_se'], '.2f')} | "
                     f"{_fmtp(r['width_d_formed'], '.2f')} |")
        L.append("")
    if "local_shear" in rep:
        ls = rep["local_shear"]
        L += ["## Global axial strain and local shear (Fig. 9)", "",
              f"| {f} | axial strain at the end | gamma_s at the end | gamma_s / axial strain "
              "| gamma_s where e_s is steady |",
              "|---:|---:|---:|---:|---:|"]
        for r in ls["per_factor"]:
            L.append(f"| {r['factor']} | {_fmtp(r['axial_strain_end'], '.3f')} | {_fmtp(r['mean'], '.3f')} +- "
                     f"{_fmtp(r['se'], '.3f')} | {_fmtp(r['ratio'], '.2f')} | {_fmtp(r['gamma_s_at_e_s_start'], '.3f')} |")
        rng = ls["range"] or [None, None]
        L += ["", f"Range {_fmtp(rng[0], '.3f')}-{_fmtp(rng[1], '.3f')} (paper: {PAPER['gamma_s_range']} across "
              "delta at 24 %).", ""]
    if rep.get("specimens"):
        sp = rep["specimens"]
        L += ["## Specimens after consolidation", "",
              f"| {f} | replicate | delta nominal | delta measured | deviation (deg) | "
              "trimmed: deviation (deg) | turn's correction (deg) | cuts | anisotropy | vs median | "
              "vs its cut | initial e (outline) | initial e (interior) |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in sp["rows"]:
            L.append(f"| {r['factor']} | {r['replicate']} | {_fmtp(r['delta_nominal'], '.1f')} | "
                     f"{_fmtp(r['delta_measured'], '.2f')} | {_fmtp(r['delta_deviation'], '+.2f')} | "
                     f"{_fmtp(r.get('trimmed_deviation'), '+.2f')} | "
                     f"{_fmtp(r.get('bedding_correction'), '+.2f')} | {r.get('bedding_cuts') or 'n/a'} | "
                     f"{_fmtp(r['anisotropy'], '.3f')} | {_fmtp(r['anisotropy_relative'], '+.1%')} | "
                     f"{_fmtp(r.get('anisotropy_kept'), '+.1%')} | "
                     f"{_fmtp(r.get('initial_void_ratio_outline'), '.4f')} | "
                     f"{_fmtp(r.get('initial_void_ratio_interior'), '.4f')} |")
        L += [f"e0 is judged on the {sp.get('void_ratio_definition', 'outline')} definition.", ""]
    if rep.get("boundary"):
        bd = rep["boundary"]
        L += ["## The membrane and the platens", "",
              f"| {f} | replicate | membrane sigma3 RMS | average sigma3 RMS | platens' sigma3 share | "
              "sigma1 LW vs platen (steady) | sigma3 LW vs membrane (steady) | membrane's sigma1 share | "
              "LW (all forces) vs boundary virial | surface voids: e - e interior (start) |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in bd["rows"]:
            L.append(f"| {r['factor']} | {r['replicate']} | {_fmtp(r['sigma3_rms'], '.2%')} | "
                     f"{_fmtp(r.get('sigma3_average_rms'), '.2%')} | {_fmtp(r.get('platen_share'), '+.2%')} | "
                     f"{_fmtp(r['sigma1_agreement'], '+.2%')} | {_fmtp(r['sigma3_agreement'], '+.2%')} | "
                     f"{_fmtp(r.get('membrane_share'), '+.2%')} | {_fmtp(r.get('virial_agreement'), '+.2%')} | "
                     f"{_fmtp(r.get('surface_voids'), '+.4f')} |")
        L += ["", "The membrane sigma3 is the lateral stress of the membrane's own loads; the average sigma3 "
              "adds the rough platens' friction (the platens' share). The surface voids column is how much "
              "the outline's void ratio exceeds that of the outline shrunk by one mean diameter before "
              "shearing: the membrane spans the voids along it instead of entering them.", ""]
    L += ["## Runs", "",
          f"| {f} | replicate | e_v steady from | e_v | e steady | e_s steady from | e_s | e_s steady? | g(e_s) |",
          "|---:|---:|---:|---:|---:|---:|---:|---|---:|"]
    for r in rep["runs"]:
        sv, se, ss = (r["steady"].get(k) or {} for k in ("volumetric_strain", "void_ratio", "e_s"))
        L.append(f"| {r['factor']} | {r['replicate']} | {_fmtp(sv.get('start_strain'), '.3f')} | "
                 f"{_fmtp(sv.get('mean'), '.4f')} +- {_fmtp(sv.get('sem'), '.2g')} | {_fmtp(se.get('mean'), '.4f')} +- "
                 f"{_fmtp(se.get('sem'), '.2g')} | {_fmtp(ss.get('start_strain'), '.3f')} | {_fmtp(ss.get('mean'), '.4f')}"
                 f" +- {_fmtp(ss.get('sem'), '.4f')} | {ss.get('steady')} | {_fmtp(ss.get('g'), '.1f')} |")
    if rep.get("figures"):
        L += ["", "## Figures", ""]
        for name, files in rep["figures"].items():
            L.append(f"* {name}: " + (", ".join(f"`{Path(f).name}`" for f in files) if files
                                      else "not drawn (no run folder with a trajectory)"))
    return "\n".join(L) + "\n"
