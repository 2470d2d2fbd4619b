"""What accuracy costs in time: run the settings study and report it (docs/accuracy_cost.md).

    python experiments/accuracy_cost.py specimens    # the study's specimen files (once)
    python experiments/accuracy_cost.py run   [--study DIR] [--jobs 2] [--only a,b] [--quick]
    python experiments/accuracy_cost.py stability [--only fast] # the presets' stability case
    python experiments/accuracy_cost.py report [--study DIR] [--out docs/accuracy_cost.md]
    python experiments/accuracy_cost.py all    (specimens, run, stability, report)

``run`` is a Hydra multirun of ``experiments/biaxial.py`` over the settings in
``conf/accuracy/`` (one file per setting: the overrides of the main job's
configuration it names), two jobs at a time with the joblib launcher; every
job is an ordinary biaxial run directory (global.nc, local.nc, status.json), so
a killed study resumes member by member (``run`` skips finished members and
resumes started ones). ``report`` reads every member, measures what users
report (:data:`QUANTITIES`), compares each setting with the reference setting
and the spread of independent specimens (the noise floor), and writes the
table, the Pareto plots and a JSON beside the data.

A setting is *as good as the reference* on a quantity when its difference from
the reference run is within ``NOISE_FACTOR`` sample standard deviations of that
quantity over independent specimens at the default settings (the seeds).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from dembench.io import write_json_atomic

ROOT = Path(__file__).resolve().parents[1]
SETTINGS_DIR = ROOT / "conf" / "accuracy"
DEFAULT_STUDY = ROOT / "outputs" / "accuracy_cost"
MEASURES_DIR = ROOT / "data" / "accuracy_cost"
"""One JSON per finished member of the full study: the report needs no run directory."""
NOISE_FACTOR = 2.0
"""Differences within this many standard deviations of the noise floor are noise."""

STEADY_FROM = 0.10
"""Axial strain from which the global steady state is averaged (the tests end at 0.15)."""

NOISE_SETTINGS = ("default", "seed_1", "seed_2", "seed_3")
"""Independent specimens at the default settings: their spread is the seed-to-seed noise."""

REPLICATE_SETTINGS = ("preset_fast", "replicate_1", "replicate_2", "replicate_3")
"""One specimen at the fast settings, as is and with perturbed initial velocities: their
spread is the run-to-run noise, what any change of setting stirs up in a chaotic test."""

REFERENCE = "reference_kn1e5"
"""The converged reference (k_n / sigma3 = 1e5, I = 4e-4, safety 0.25; the reference preset's
member since 2026-12-21): every member is judged against it."""

FIRST_REFERENCE = "reference"
"""The study's first reference (k_n / sigma3 = 3e4): every member is judged against it too, and
the quick study, which has no other, against it alone."""

PRESETS = {"fast": "preset_fast", "reference": REFERENCE}
"""Each preset (conf/preset/<name>.yaml) and the study member that measures it."""

PAPER_STRAIN, PAPER_PARTICLES = 0.24, 18000
"""The projection: one test of the paper's largest specimen to its final strain."""

QUANTITIES = {
    # name: (label, units, how the error is expressed)
    "peak_stress_ratio": ("peak stress ratio", "1", "absolute"),
    "peak_axial_strain": ("axial strain at the peak", "1", "absolute"),
    "steady_stress_ratio": ("steady stress ratio", "1", "absolute"),
    "steady_void_ratio": ("steady global void ratio", "1", "absolute"),
    "steady_volumetric_strain": ("steady volumetric strain", "1", "absolute"),
    "band_void_ratio": ("band void ratio at the plateau", "1", "absolute"),
    "band_inclination": ("band inclination from sigma3", "deg", "absolute"),
    "band_width": ("band width", "mean diameters", "absolute"),
    "energy_balance": ("largest energy balance error / work", "1", "value"),
}


def setting_names() -> list[str]:
    """Names of the settings in conf/accuracy/ (file stems, but not ``_base``), sorted."""
    return sorted(p.stem for p in SETTINGS_DIR.glob("*.yaml") if not p.stem.startswith("_"))


def setting_config(name: str):
    """The main job's configuration with setting ``name`` applied, as Hydra composes it."""
    from hydra import compose, initialize_config_dir

    import _config

    _config.register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        return compose("biaxial", overrides=[f"+accuracy={name}"])


def setting_specimen(name: str) -> str | None:
    """The specimen file setting ``name`` runs on."""
    return setting_config(name).specimen.path


def setting_description(name: str) -> str:
    """The one-line description that heads a setting's file (its second line)."""
    lines = (SETTINGS_DIR / f"{name}.yaml").read_text().splitlines()
    return lines[1].lstrip("# ").strip() if len(lines) > 1 else name


# --------------------------------------------------------------------------- the specimens

SHIPPED = "data/specimen_1500_delta0.nc"
SPECIMENS = {
    **{f"data/specimen_1500_seed{k}.nc": ("fabricate", dict(n_particles=1500, seed=k))
       for k in (1, 2, 3)},
    **{f"data/specimen_1500_delta0_kn{kn:.0e}.nc".replace("e+0", "e").replace("e+", "e"):
       ("reconsolidate", dict(normal_stiffness=kn)) for kn in (1e8, 3e8, 3e9, 1e10)},
}
"""The study's specimens beyond the shipped one, and how each is made: independent
deposits (``fabricate(1500, seed=k)`` with the shipped specimen's protocol) for the
noise floor, and the shipped specimen consolidated again to sigma0 with another
contact stiffness (a run must start in equilibrium with its own stiffness)."""


def make_specimens(paths=None, progress=None) -> list[str]:
    """Make the study's specimen files that do not exist yet; returns the paths made.

    Each is written under a temporary name and renamed, so a killed run leaves
    no half-written file (run again to make the rest).
    """
    from dembench.specimen import Specimen, consolidate, fabricate

    made = []
    for path, (how, kw) in SPECIMENS.items():
        if paths is not None and path not in paths or (ROOT / path).exists():
            continue
        t0, c0 = time.perf_counter(), time.process_time()
        if how == "fabricate":
            # as the study's specimens were made (consolidation counted the rattlers then)
            specimen = fabricate(kw["n_particles"], seed=kw["seed"], progress=progress,
                                 rattlers="included")
        else:
            shipped = Specimen.load(ROOT / SHIPPED)
            specimen = consolidate(shipped, shipped.attrs["sigma0"],
                                   shipped.attrs["consolidation_friction"],
                                   normal_stiffness=kw["normal_stiffness"], progress=progress)
            specimen.attrs["reconsolidated_from"] = SHIPPED
        specimen.attrs.update(fabrication_wall_time_s=time.perf_counter() - t0,
                              fabrication_cpu_time_s=time.process_time() - c0)
        specimen.save(ROOT / path)
        print(f"accuracy_cost: {path}: {specimen.n} particles, e = {specimen.void_ratio:.4f}, "
              f"{time.process_time() - c0:.0f} CPU s", flush=True)
        made.append(path)
    return made


# --------------------------------------------------------------------------- running the study

def member_dir(study: Path, name: str) -> Path:
    """Run directory of setting ``name`` in the study (the multirun's subdir is the setting)."""
    return study / name


def member_state(run_dir: Path) -> str:
    """'done', 'started' (a checkpoint to resume from) or 'new'."""
    status = run_dir / "status.json"
    if not status.exists():
        return "new"
    try:
        return "done" if json.loads(status.read_text()).get("done") else "started"
    except (OSError, json.JSONDecodeError):
        return "started"


def _multirun(args: list[str], jobs: int, study: Path, env: dict) -> int:
    cmd = [sys.executable, str(ROOT / "experiments" / "biaxial.py"), "-m", *args,
           f"hydra.sweep.dir={study}", "hydra.sweep.subdir=${hydra:runtime.choices.accuracy}"]
    if jobs > 1:
        cmd += ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={jobs}"]
    print("accuracy_cost:", " ".join(cmd), flush=True)
    return subprocess.call(cmd, cwd=ROOT, env=env)


def run_study(study: Path, names: list[str], jobs: int = 2, extra: list[str] = (),
              per_member: dict | None = None) -> int:
    """Run the settings ``names`` that are not finished yet; started ones are resumed.

    ``extra`` overrides go to every new member, ``per_member[name]`` to that one after them.
    """
    per_member = per_member or {}
    unknown = sorted(set(names) - set(setting_names()))
    if unknown:
        raise SystemExit(f"--only: no such setting(s) {unknown}; settings are {setting_names()}")
    study.mkdir(parents=True, exist_ok=True)
    # Each job is serial (N < the parallel threshold) and jobs share the cores.
    env = dict(os.environ, NUMBA_NUM_THREADS=os.environ.get("NUMBA_NUM_THREADS", "1"))
    state = {n: member_state(member_dir(study, n)) for n in names}
    status = 0
    started = [n for n in names if state[n] == "started"]
    new = [n for n in names if state[n] == "new"]
    if started:
        # resumed one by one (a resumed run takes no other override), `jobs` at a time
        running = []
        for n in started:
            cmd = [sys.executable, str(ROOT / "experiments" / "biaxial.py"),
                   f"resume={member_dir(study, n)}"]
            print("accuracy_cost:", " ".join(cmd), flush=True)
            running.append(subprocess.Popen(cmd, cwd=ROOT, env=env))
            while len(running) >= jobs:
                status |= running.pop(0).wait()
        for p in running:
            status |= p.wait()
    # Members with the same extra overrides share one multirun; a member's own override
    # of a key replaces the common one.
    groups: dict[tuple, list[str]] = {}
    for n in new:
        overrides = {o.split("=", 1)[0]: o for o in (*extra, *per_member.get(n, ()))}
        groups.setdefault(tuple(overrides.values()), []).append(n)
    for overrides, members in groups.items():
        status |= _multirun(["+accuracy=" + ",".join(members), *overrides], jobs, study, env)
    for n in names:
        print(f"accuracy_cost: {n:>20s}: {member_state(member_dir(study, n))}")
    return status


# --------------------------------------------------------------------------- measuring a member

def global_quantities(run_dir: Path, steady_from: float = STEADY_FROM) -> dict:
    """Peak, steady-state and energy quantities of one run from its global.nc.

    The peak is the largest frame value of the boundary stress ratio; the steady
    values are means over the frames with axial strain >= ``steady_from``.
    """
    from dembench.io import open_series

    with open_series(run_dir / "global.nc") as gs:
        ea = gs["axial_strain"].values
        ratio = gs["stress_ratio"].values
        ev = gs["volumetric_strain"].values
        e = gs["void_ratio" if "void_ratio" in gs else "void_ratio_direct"].values
        balance = gs["energy_balance_relative"].values
    k = int(np.nanargmax(ratio))
    steady = ea >= steady_from
    if not steady.any():
        raise ValueError(f"{run_dir}: no frame reaches axial strain {steady_from} (last "
                         f"{ea[-1]:.4f}); the steady state is averaged from there")
    return dict(peak_stress_ratio=float(ratio[k]), peak_axial_strain=float(ea[k]),
                steady_stress_ratio=float(np.mean(ratio[steady])),
                steady_void_ratio=float(np.mean(e[steady])),
                steady_volumetric_strain=float(np.mean(ev[steady])),
                energy_balance=float(np.nanmax(np.abs(balance))),
                final_axial_strain=float(ea[-1]))


def overlap_quantities(run_dir: Path) -> dict:
    """Particle-particle overlaps of the last frame / area of the smaller particle: mean, max."""
    from dembench.io import open_trajectory, read_frame, read_static

    with open_trajectory(run_dir / "trajectory.nc") as ds:
        static = read_static(ds)
        i, j, overlap = read_frame(ds, -1, velocities=False).overlap_pairs()
    area = np.asarray(static["shape_area"])[np.asarray(static["shape_index"])]
    rel = overlap / np.minimum(area[i], area[j])
    return dict(overlap_mean=float(rel.mean()) if rel.size else 0.0,
                overlap_max=float(rel.max()) if rel.size else 0.0)


RATE_LINE = re.compile(r"(?:frame \d+|\d+ frame\(s\) after the first) ran at [0-9.]+ M "
                       r"particle-steps/s \(([0-9.]+) M per CPU-second\)")
"""The log's progress line (before 2026-12-16 20:00: "frame 2 ran at ...")."""


def cost_quantities(run_dir: Path) -> dict:
    """Cost of one run and what predicted it (status.json, config.yaml, biaxial.log).

    ``predicted_time`` is the CPU time the experiment predicted before it started:
    from the throughput it measured at start-up (status.json ``predicted_cpu_time``,
    runs from 2026-12-21 on), else from the assumed constant
    (``_config.predicted_seconds``: steps x (fixed + N / rate)); ``calibrated``
    says which. ``eta_time`` the run's total at the CPU rate its log states last
    (after ten frames, or two; the first frame carries the kernels' compilation).
    CPU rates, because the members share the cores: on a free core the wall
    rate is the same.
    """
    from _config import predicted_seconds

    status = json.loads((run_dir / "status.json").read_text())
    summary = status.get("summary", {})
    n = int(status["n_particles"])
    calibrated = "predicted_cpu_time" in status
    # the last frame runs to the final strain exactly: the steps are those of the last checkpoint
    steps = int(status["checkpoint_step"]) - int(status.get("step0", 0))
    eta = math.nan
    log = run_dir / "biaxial.log"
    if log.exists():
        rates = RATE_LINE.findall(log.read_text())
        if rates:
            eta = int(status["predicted_steps"]) * n / (float(rates[-1]) * 1e6)
    return dict(wall_time=float(summary.get("wall_time_total", status.get("wall_time"))),
                cpu_time=float(summary.get("cpu_time_total", math.nan)),
                steps=steps, particle_steps=n * steps, n_particles=n, dt=float(status["dt"]),
                predicted_time=float(status["predicted_cpu_time"]) if calibrated
                else predicted_seconds(n, int(status["predicted_steps"])),
                calibrated=calibrated,
                eta_time=eta, inertial_number=float(summary.get("inertial_number", math.nan)))


def engine_settings(cfg) -> dict:
    """The engine settings of a configuration that the presets' stability case takes."""
    return dict(stiffness_ratio=cfg.material.normal_stiffness / cfg.loading.sigma3,
                safety_factor=float(cfg.loading.safety_factor),
                restitution=float(cfg.material.restitution),
                local_damping=float(cfg.loading.local_damping))


def setting_quantities(run_dir: Path) -> dict:
    """The knobs a member ran with (its config.yaml), as the report and the presets use them."""
    from omegaconf import OmegaConf

    cfg = OmegaConf.load(run_dir / "config.yaml")
    engine = engine_settings(cfg)
    return dict(stiffness_over_sigma3=engine.pop("stiffness_ratio"), **engine,
                density_scaling=float(cfg.loading.density_scaling),
                final_strain=float(cfg.loading.final_axial_strain),
                n_frames=int(cfg.output.n_frames))


def band_quantities(run_dir: Path, steady_from: float = STEADY_FROM) -> dict:
    """Band void ratio, inclination and width in the steady state, from the run's local.nc.

    Means over the frames with axial strain >= ``steady_from``: the void ratio of
    the union of the masks (eq. (4)'s e_s), and the inclination (from sigma3,
    folded into [0, 90] deg) and width (mean diameters) averaged over the
    *active* bands (those that carry masks: still shearing, the run analysis's
    ``active_fraction``) tracked at each frame. An arm of the X that stopped
    shearing keeps a band in the rotation field, but its line and width are no
    longer those of the localisation (docs/local-measures.md).
    """
    import xarray as xr

    with xr.open_dataset(run_dir / "local.nc") as ds:
        steady = ds["axial_strain"].values >= steady_from
        e_s = ds["e_s"].values[steady] if "e_s" in ds else np.array([])  # no mask: no e_s
        tracked = ds["band_detected"].values[steady].astype(bool)
        if "band_active" in ds:
            tracked &= ds["band_active"].values.astype(bool)[None, :]
        inclination = np.abs(ds["band_inclination"].values[steady])
        width = ds["band_width_d"].values[steady]
    inclination = np.where(inclination > 90.0, 180.0 - inclination, inclination)
    if not tracked.any():
        return dict(band_void_ratio=float(np.nanmean(e_s)) if e_s.size else math.nan,
                    band_inclination=math.nan, band_width=math.nan)
    return dict(band_void_ratio=float(np.nanmean(e_s)),
                band_inclination=float(np.nanmean(inclination[tracked])),
                band_width=float(np.nanmean(width[tracked])))


# --------------------------------------------------------------------------- presets' stability

def preset_settings(preset: str) -> dict:
    """The engine settings of a preset's member that the stability case takes."""
    return engine_settings(setting_config(PRESETS[preset]))


def run_preset_stability(store: Path, quick: bool = False, names=None) -> dict:
    """``dembench.stability``'s case at each preset's settings; rows kept in ``store``.

    Returns {preset: summary}; each summary (passed, rows, failures, the rows) is
    also written to ``store/stability_<preset>.json``.
    """
    from dataclasses import asdict

    from dembench.stability import at_settings

    out = {}
    for preset in names or PRESETS:
        settings = preset_settings(preset)
        c0 = time.process_time()
        rows = at_settings(quick=quick, **settings)
        summary = dict(preset=preset, settings=settings, quick=quick,
                       rows=len(rows), passed=sum(r.passed for r in rows),
                       failures=[r.failure() for r in rows if not r.passed],
                       cpu_time=time.process_time() - c0,
                       table=[{k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                               for k, v in asdict(r).items()} for r in rows])
        for r in rows:
            print(r.line(), flush=True)
        store.mkdir(parents=True, exist_ok=True)
        path = store / f"stability_{preset}.json"
        write_json_atomic(path, summary)
        out[preset] = summary
    return out


def stored_stability(store: Path | None) -> dict:
    """The presets' stability summaries kept in ``store`` that were run at the presets'
    current settings ({} when none)."""
    if store is None:
        return {}
    out = {}
    for preset in PRESETS:
        path = store / f"stability_{preset}.json"
        if path.exists():
            summary = json.loads(path.read_text())
            if summary["settings"] == preset_settings(preset):
                out[preset] = summary
    return out


# --------------------------------------------------------------------------- the skin

SKINS = (0.05, 0.1, 0.2, 0.4)
"""Verlet skins of the skin study, mean diameters (the engine's default 0.1)."""


def skin_study(checkpoint: Path, steps: int = 3000, repeats: int = 2, skins=SKINS) -> dict:
    """Cost of the Verlet skin on a biaxial run's checkpoint, and whether it changes a result.

    Each skin continues the checkpoint for ``steps`` steps on one thread,
    ``repeats`` times in turn (so a change of the machine's load is shared);
    the CPU time is the fastest repeat. Positions, angles and velocities at the
    end are compared bitwise with the default skin's.
    """
    from dembench.engine import Simulation

    warm = Simulation.from_checkpoint(checkpoint, parallel=False)
    d = warm.skin / 0.1                           # the stored skin is the default 0.1 d
    warm.run(50, progress=False)                  # compiles the kernels outside the timing
    cpu = {f: [] for f in skins}
    out = {}
    for _ in range(repeats):
        for f in skins:
            sim = Simulation.from_checkpoint(checkpoint, parallel=False, skin=f * d)
            r0, c0 = sim.neighbours.n_rebuilds, time.process_time()
            sim.run(steps, progress=False)
            cpu[f].append(time.process_time() - c0)
            out[f] = dict(rebuilds=sim.neighbours.n_rebuilds - r0, pairs=len(sim.neighbours.pairs),
                          end=np.concatenate([sim.state.positions.ravel(), sim.state.angles,
                                              sim.state.velocities.ravel()]))
    base = out[0.1]["end"]
    rows = {f"{f:g}": dict(rebuilds_per_1000_steps=1000.0 * o["rebuilds"] / steps,
                           pairs=o["pairs"],
                           cpu_us_per_particle_step=1e6 * min(cpu[f]) / (steps * sim.n),
                           bitwise_equal=bool(np.array_equal(o["end"], base)))
            for f, o in out.items()}
    return dict(checkpoint=str(checkpoint), steps=steps, repeats=repeats, rows=rows,
                load_average=os.getloadavg()[0])


def skin_table(study: dict) -> str:
    """The skin study as Markdown."""
    lines = ["| skin / d | rebuilds per 1000 steps | pairs in the list | CPU us per "
             "particle-step | end state bitwise equal to skin 0.1 d |", "|---|---|---|---|---|"]
    for f, r in study["rows"].items():
        lines.append(f"| {f} | {r['rebuilds_per_1000_steps']:.2f} | {r['pairs']} | "
                     f"{r['cpu_us_per_particle_step']:.3f} | {'yes' if r['bitwise_equal'] else 'no'} |")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- the report

def _spread(rows: dict, names) -> dict:
    """Sample standard deviation (ddof 1) of each quantity over the finished ``names``."""
    have = [rows[n] for n in names if n in rows]
    if len(have) < 3:
        raise ValueError(f"noise floor: needs at least 3 of {names} finished, "
                         f"have {[n for n in names if n in rows]}")
    return {k: float(np.std([r[k] for r in have], ddof=1)) for k in QUANTITIES
            if all(k in r and np.isfinite(r[k]) for r in have)}


def noise_sources(rows: dict) -> dict:
    """The spread of each quantity over the independent specimens ("specimens") and,
    once three of them have finished, over the replicates of one run ("replicates")."""
    out = {"specimens": _spread(rows, NOISE_SETTINGS)}
    try:
        out["replicates"] = _spread(rows, REPLICATE_SETTINGS)
    except ValueError:
        pass
    return out


def noise_floor(rows: dict) -> dict:
    """Per quantity, the larger of the seed-to-seed and the run-to-run standard deviation.

    Both are sampling noise of one 1500-pentagon test: a setting's difference from
    the reference is evidence against it only beyond what either stirs up.
    """
    sources = noise_sources(rows)
    return {k: max(src[k] for src in sources.values() if k in src)
            for k in sources["specimens"]}


def judge(rows: dict, reference: str = FIRST_REFERENCE) -> dict:
    """Per setting and quantity: difference from the reference, and whether it is noise.

    Until the reference and three independent specimens have finished there is
    nothing to judge against: ``missing`` says what is lacking, ``verdicts`` is empty.
    """
    missing = [] if reference in rows else [f"the reference setting {reference!r}"]
    try:
        noise = noise_floor(rows)
    except ValueError as exc:
        missing.append(str(exc))
    if missing:
        return dict(noise={}, verdicts={}, missing="; ".join(missing))
    ref = rows[reference]
    out = {}
    for name, r in rows.items():
        verdict = {}
        for k in noise:
            if k not in r or k not in ref:
                continue
            if QUANTITIES[k][2] == "value":     # judged by its own size, not by a difference
                diff = r[k]
            else:
                diff = r[k] - ref[k]
            verdict[k] = dict(difference=float(diff),
                              in_noise=bool(abs(diff) <= NOISE_FACTOR * noise[k])
                              if QUANTITIES[k][2] != "value" else bool(abs(diff) <= 1e-2))
        out[name] = verdict
    return dict(noise=noise, verdicts=out, missing=None)


def _fmt(x, k=None) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    if k in ("wall_time", "cpu_time"):
        return f"{x:.0f}"
    return f"{x:.4g}"


def _all_in_noise(verdict: dict) -> str:
    """'yes' when every judged quantity is in the noise, 'no' when one is not, '-' unjudged."""
    return "-" if not verdict else "yes" if all(x["in_noise"] for x in verdict.values()) else "no"


def markdown_table(rows: dict, judged: dict) -> str:
    """The study's table: cost, then every quantity with its difference from the reference."""
    qs = [k for k in QUANTITIES if any(k in r for r in rows.values())]
    head = (["setting", "what", "wall s", "CPU s", "particle-steps", "CPU speed-up vs default", "overlap mean"]
            + [QUANTITIES[k][0] for k in qs] + ["all in noise"])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    base = rows.get("default", {}).get("cpu_time")
    for name in sorted(rows, key=lambda n: rows[n]["cpu_time"]):
        r, v = rows[name], judged["verdicts"].get(name, {})
        cells = [name, setting_description(name), _fmt(r["wall_time"], "wall_time"),
                 _fmt(r.get("cpu_time"), "cpu_time"), f"{r['particle_steps']:.3g}",
                 _fmt(base / r["cpu_time"]) if base else "-", _fmt(r.get("overlap_mean"))]
        for k in qs:
            if k not in v:
                cells.append(_fmt(r.get(k)))
                continue
            mark = "" if v[k]["in_noise"] else " **x**"
            cells.append(f"{_fmt(r[k])} ({v[k]['difference']:+.3g}){mark}")
        cells.append(_all_in_noise(v))
        lines.append("| " + " | ".join(cells) + " |")
    if judged["missing"]:
        return ("\n".join(lines) + f"\n\nNot judged yet (values only): missing "
                f"{judged['missing']}.\n")
    sources = noise_sources(rows)
    reps = sources.get("replicates", {})
    noise = ["| quantity | 1 sd over specimens | 1 sd over replicates | judged in noise when "
             "abs(difference) <= |", "|---|---|---|---|"]
    for k in judged["noise"]:
        bound = (f"{NOISE_FACTOR:g} sd = {NOISE_FACTOR * judged['noise'][k]:.3g}"
                 if QUANTITIES[k][2] != "value" else "value <= 0.01")
        noise.append(f"| {QUANTITIES[k][0]} ({QUANTITIES[k][1]}) | "
                     f"{sources['specimens'][k]:.3g} | {_fmt(reps.get(k))} | {bound} |")
    return "\n".join(lines) + "\n\n" + "\n".join(noise) + "\n"


def cost_model_table(rows: dict) -> str:
    """How well the prediction and the logged ETA foresaw each run's cost.

    The ETA is the run's total at the rate its log states after ten frames (or
    two). ``steps x I x safety / (strain x sqrt(k_n / sigma3))`` is the constant of the
    step-count model (the same for every setting on one specimen when the model
    holds); the prediction (from the start-up measurement, or for older members
    the assumed constant: column "from") is compared with the run's CPU time
    (every member is serial) and the ETA with the prediction.
    """
    head = ["setting", "k_n/sigma3", "I", "safety", "frames", "steps", "step constant",
            "predicted CPU s", "from", "ETA (CPU) s", "CPU s", "wall s",
            "CPU / prediction", "ETA / prediction"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name in sorted(rows, key=lambda n: rows[n]["cpu_time"]):
        r = rows[name]
        if "predicted_time" not in r:
            continue
        const = (r["steps"] * r["inertial_number"] * r["safety_factor"]
                 / (r["final_strain"] * math.sqrt(r["stiffness_over_sigma3"])))
        cells = [name, f"{r['stiffness_over_sigma3']:.3g}", f"{r['inertial_number']:.2g}",
                 f"{r['safety_factor']:g}", str(r["n_frames"]), str(r["steps"]), f"{const:.3g}",
                 _fmt(r["predicted_time"], "cpu_time"),
                 "start-up" if r.get("calibrated") else "constant",
                 _fmt(r["eta_time"], "cpu_time"),
                 _fmt(r["cpu_time"], "cpu_time"), _fmt(r["wall_time"], "wall_time"),
                 f"{r['cpu_time'] / r['predicted_time']:.2f}",
                 f"{r['eta_time'] / r['predicted_time']:.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def preset_table(rows: dict, judged: dict, stability: dict, second: dict | None = None) -> str:
    """The presets: their settings, measured cost, verdict and the projected paper-scale run.

    A test to ``PAPER_STRAIN`` needs the member's steps x PAPER_STRAIN / its final
    strain (the step and the strain rate depend on the particles, not on their
    number); its CPU time is projected at the member's own CPU time per
    particle-step (1500 particles, one core). ``second``: the verdicts against
    :data:`FIRST_REFERENCE` (``judge(rows, FIRST_REFERENCE)``), a column when given.
    """
    head = ["preset", "measured by", "k_n/sigma3", "I", "safety", "restitution",
            "CPU s (1500, 15 %)", "CPU us per particle-step", "speed-up vs default",
            "all in noise"] + ([f"all in noise vs {FIRST_REFERENCE}"] if second else []) + [
            "stability at its settings",
            f"steps to {PAPER_STRAIN:.0%}",
            f"CPU h, {PAPER_PARTICLES} to {PAPER_STRAIN:.0%} (projected)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    base = rows.get("default", {}).get("cpu_time")
    for preset, member in PRESETS.items():
        r = rows.get(member)
        if r is None:
            lines.append(f"| {preset} | {member} (not run yet) |" + " - |" * (len(head) - 2))
            continue
        v = judged["verdicts"].get(member, {})
        per_ps = r["cpu_time"] / r["particle_steps"]
        steps = r["steps"] * PAPER_STRAIN / r["final_strain"]
        st = stability.get(preset)
        cells = [preset, member, f"{r['stiffness_over_sigma3']:.3g}",
                 f"{r['inertial_number']:.2g}", f"{r['safety_factor']:g}",
                 f"{r['restitution']:g}", _fmt(r["cpu_time"], "cpu_time"),
                 f"{per_ps * 1e6:.2f}", _fmt(base / r["cpu_time"]) if base else "-",
                 _all_in_noise(v)] + ([_all_in_noise(second["verdicts"].get(member, {}))]
                                      if second else []) + [
                 "-" if st is None else f"{st['passed']}/{st['rows']} rows passed",
                 f"{steps:.3g}", f"{PAPER_PARTICLES * steps * per_ps / 3600:.3g}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def pareto_front(points) -> list[int]:
    """Indices of the points (cost, error) that no other point beats in both, by cost."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front


def pareto_plots(rows: dict, judged: dict, out: Path, reference: str = FIRST_REFERENCE) -> list[Path]:
    """One plot per quantity: |difference from the reference| against CPU time.

    The cost axis is the run's CPU time: each member is a serial job, and its wall
    time depends on what else holds the cores (the table gives both).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    names = [n for n in rows if n != reference]
    for k in judged["noise"]:
        pts = [(rows[n]["cpu_time"], abs(judged["verdicts"][n][k]["difference"]))
               for n in names if k in judged["verdicts"][n]]
        if not pts:
            continue
        labelled = [n for n in names if k in judged["verdicts"][n]]
        fig, ax = plt.subplots(figsize=(6, 4))
        xs, ys = zip(*pts)
        ax.scatter(xs, ys, s=14, color="tab:blue", zorder=3)
        for n, x, y in zip(labelled, xs, ys):
            ax.annotate(n, (x, y), fontsize=6, xytext=(2, 2), textcoords="offset points")
        front = pareto_front(pts)
        ax.plot([xs[i] for i in front], [ys[i] for i in front], color="tab:green", lw=1,
                label="Pareto front")
        if QUANTITIES[k][2] != "value":
            ax.axhspan(0, NOISE_FACTOR * judged["noise"][k], color="0.85", zorder=0,
                       label=f"noise ({NOISE_FACTOR:g} sd)")
        ax.set_xscale("log")
        ax.set_xlabel("CPU time of the run, s")
        ax.set_ylabel(f"|difference from reference| ({QUANTITIES[k][1]})"
                      if QUANTITIES[k][2] != "value" else QUANTITIES[k][1])
        ax.set_title(QUANTITIES[k][0], fontsize=10)
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = out / f"accuracy_{k}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        files.append(path)
    return files


RESULTS_BEGIN, RESULTS_END = "<!-- results:begin -->", "<!-- results:end -->"


def write_report(study: Path, doc: Path | None, steady_from: float = STEADY_FROM,
                 store: Path | None = None) -> dict:
    """Measure every finished member, judge them, write study/report.json, plots and ``doc``.

    ``doc`` keeps its hand-written text; what lies between the results markers is
    replaced (the markers are appended when missing). With ``store``, each
    finished member's measures are kept there as JSON, and members whose run
    directory is gone are taken from it.
    """
    rows = {}
    for name in setting_names():
        d = member_dir(study, name)
        stored = None if store is None else store / f"{name}.json"
        if member_state(d) == "done":
            rows[name] = dict(global_quantities(d, steady_from), **overlap_quantities(d),
                              **cost_quantities(d), **setting_quantities(d),
                              **(band_quantities(d, steady_from) if (d / "local.nc").exists()
                                 else {}))
            if stored is not None:
                store.mkdir(parents=True, exist_ok=True)
                write_json_atomic(stored, dict(rows[name], setting=name))
        elif stored is not None and stored.exists():
            rows[name] = {k: v for k, v in json.loads(stored.read_text()).items()
                          if k != "setting"}
    reference = REFERENCE if REFERENCE in rows else FIRST_REFERENCE
    judged = judge(rows, reference)
    second = (judge(rows, FIRST_REFERENCE)
              if reference != FIRST_REFERENCE and FIRST_REFERENCE in rows else None)
    report = dict(study=str(study), steady_from=steady_from, noise_factor=NOISE_FACTOR,
                  reference=reference, rows=rows, **judged,
                  written=time.strftime("%Y-%m-%d %H:%M:%S"))
    if second is not None:
        report["against_" + FIRST_REFERENCE] = second["verdicts"]
    (study / "report.json").write_text(json.dumps(report, indent=1))
    figdir = (doc.parent / "figures") if doc is not None else study
    figdir.mkdir(parents=True, exist_ok=True)
    plots = pareto_plots(rows, judged, figdir, reference)
    if doc is not None:
        body = (f"Differences from `{reference}` ({setting_description(reference)}).\n\n"
                + markdown_table(rows, judged)
                + (f"\n### Against `{FIRST_REFERENCE}` ({setting_description(FIRST_REFERENCE)})"
                   "\n\nThe same members, each difference taken from the first reference "
                   "(the same noise floor).\n\n" + markdown_table(rows, second)
                   if second is not None else "")
                + "\n### Presets\n\n"
                + preset_table(rows, judged, stored_stability(store), second)
                + "\n### Cost model\n\n" + cost_model_table(rows) + "\n"
                + ("\n### Verlet skin\n\n" + skin_table(json.loads(skin.read_text())) + "\n"
                   if store is not None and (skin := store / "skin.json").exists() else "")
                ) + "\n".join(
            f"![{p.stem}]({os.path.relpath(p, doc.parent)})" for p in plots) + "\n"
        text = doc.read_text() if doc.exists() else ""
        block = f"{RESULTS_BEGIN}\n{body}{RESULTS_END}"
        if RESULTS_BEGIN in text and RESULTS_END in text:
            a, rest = text.split(RESULTS_BEGIN, 1)
            text = a + block + rest.split(RESULTS_END, 1)[1]
        else:
            text += "\n" + block + "\n"
        tmp = doc.with_suffix(".tmp")
        tmp.write_text(text)
        os.replace(tmp, doc)
    return report


# --------------------------------------------------------------------------- command line

QUICK_OVERRIDES = ["specimen.path=tests/data/specimen_200.nc",
                   "loading.final_axial_strain=0.006", "output.n_frames=6",
                   "output.checkpoint_every=3", "output.recording=false", "output.figure=false"]
QUICK_SETTINGS = ["reference", "default", "safety_0.5", "seed_1", "seed_2"]
QUICK_MEMBERS = {**{f"seed_{k}": [f"specimen.path=tests/data/specimen_200_seed{k}.nc"]
                    for k in (1, 2)},
                 "reference": ["material.normal_stiffness=1e9"]}
"""The quick study's own overrides: independent specimens (fabricate(200, seed=k), made by
tests/data/make_specimen_200.py), and a reference at the test specimens' stiffness
(it keeps the smaller inertial number and time step)."""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("command", choices=["specimens", "run", "stability", "skin", "report", "all"])
    ap.add_argument("--study", type=Path, default=None, help="study directory")
    ap.add_argument("--jobs", type=int, default=2, help="runs at a time (default 2)")
    ap.add_argument("--only", default=None, help="comma-separated settings (default: all)")
    ap.add_argument("--out", type=Path, default=None,
                    help="Markdown document to write the results into (default "
                         "docs/accuracy_cost.md; none with --quick)")
    ap.add_argument("--quick", action="store_true",
                    help="a tiny specimen to 1 %% strain: checks the pipeline, not the physics")
    a = ap.parse_args(argv)
    if a.jobs < 1:
        ap.error(f"--jobs = {a.jobs}: must be >= 1")
    study = a.study or (DEFAULT_STUDY.with_name("accuracy_cost_quick") if a.quick
                        else DEFAULT_STUDY)
    names = a.only.split(",") if a.only else (QUICK_SETTINGS if a.quick else setting_names())
    status = 0
    if a.command in ("specimens", "all") and not a.quick:
        make_specimens(None if not a.only else {setting_specimen(n) for n in names})
    if a.command in ("run", "all"):
        status = run_study(study, names, a.jobs, QUICK_OVERRIDES if a.quick else [],
                           QUICK_MEMBERS if a.quick else None)
    if a.command == "stability" or a.command == "all" and not a.quick:
        presets = None if not a.only else [p for p in PRESETS if PRESETS[p] in names or p in names]
        result = run_preset_stability(study if a.quick else MEASURES_DIR,
                                      quick=a.quick, names=presets)
        status |= int(any(r["failures"] for r in result.values()))
    if a.command == "skin" or a.command == "all" and not a.quick:
        checkpoint = member_dir(study, "default") / "checkpoint.npz"
        if not checkpoint.exists():
            raise SystemExit(f"skin: needs the default member's checkpoint {checkpoint} (run it first)")
        MEASURES_DIR.mkdir(parents=True, exist_ok=True)
        write_json_atomic(MEASURES_DIR / "skin.json", skin_study(checkpoint))
        print(skin_table(json.loads((MEASURES_DIR / "skin.json").read_text())))
    if a.command in ("report", "all"):
        doc = a.out if a.out is not None else (None if a.quick
                                               else ROOT / "docs" / "accuracy_cost.md")
        write_report(study, doc, steady_from=0.005 if a.quick else STEADY_FROM,
                     store=None if a.quick else MEASURES_DIR)
    return status


if __name__ == "__main__":
    sys.exit(main())
