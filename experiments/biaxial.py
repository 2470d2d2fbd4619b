"""Biaxial compression of a pentagon specimen at constant sigma3 (the paper's Fig. 4/5 runs).

    python experiments/biaxial.py                                   # conf/biaxial.yaml
    python experiments/biaxial.py specimen=paper_c loading.sigma3=100e3
    python experiments/biaxial.py specimen.n_particles=4500 loading.axial_strain_rate=0.5
    python experiments/biaxial.py resume=outputs/biaxial/2026-12-13_04-00-00   # continue a killed run

The run directory (Hydra's, or the one given by ``resume``) receives:

    config.yaml      the full resolved configuration (also in every .nc file's attributes)
    specimen.nc      the specimen the test started from (dembench.specimen.Specimen)
    trajectory.nc    per-frame particle states, contacts and outline (dembench.io)
    global.nc        per-frame global measures with units (dembench.measure.global_measures)
    checkpoint.npz   the latest checkpoint (every output.checkpoint_every frames)
    run.rrd          rerun recording (every output.record_every-th frame)
    biaxial.png      stress ratio and volumetric strain vs axial strain, deformed specimen
    status.json      progress: last checkpointed frame and step, wall time, done or not

Everything physical is checked before anything is simulated. The loop is
frame by frame: advance ``frame_every`` steps, measure, append to the files
(synced each frame), checkpoint every so many frames. ``resume=<run dir>``
restarts from the checkpoint, keeps the frames up to it (later ones are
overwritten) and replays them into a new run.rrd, so that the finished run is
the same as an unbroken one.
"""

from __future__ import annotations

import json
import logging
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _config import (BiaxialConfig, ConfigError, check_ranges, check_time_step,  # noqa: E402
                     register, to_config)

from dembench import __version__  # noqa: E402
from dembench import specimen as sp  # noqa: E402
from dembench.engine import Simulation  # noqa: E402
from dembench.io import (SeriesWriter, TrajectoryWriter, frames_through_step,  # noqa: E402
                         open_series, open_trajectory, read_frame, read_static,
                         write_json_atomic, write_text_atomic)
from dembench.measure.global_measures import UNITS, Reference, global_measures  # noqa: E402

CHECKPOINT = "checkpoint.npz"
log = logging.getLogger("biaxial")


# --------------------------------------------------------------------------- the library side

def critical_time_step(shapes, material, loading) -> float:
    """Critical time step (s) of these shapes with the material and density scaling.

    A probe Simulation of one particle of each shape, far apart, is built (not run),
    so the bound is the engine's own single-contact bound (stiffest contact,
    lightest particle, tangential stiffness included). The specimen's contact
    network lowers it further (0.8 x for the shipped one); the engine checks a
    ``loading.time_step`` against that when the test is built.
    """
    from dembench.engine import ContactFriction, ContactLaw, Particles, Scene, Simulation

    s = shapes.n_shapes
    pitch = 4.0 * float(shapes.circumradius.max())
    pos = np.column_stack([pitch * np.arange(s), np.zeros(s)])
    particles = Particles(shapes, np.arange(s), pos, density=material.density)
    scene = Scene(particles, ContactLaw(material.normal_stiffness), [],
                  [ContactFriction(material.friction, material.stiffness_ratio)])
    return Simulation(scene, density_scaling=loading.density_scaling).critical_dt


class LoadingFactory:
    """Builds the test from ``dembench.specimen`` and ``dembench.loading.BiaxialTest``.

    The protocol the experiment needs (the stand-in in tests/experiments has it too):
    ``shapes(cfg)`` without simulating, ``specimen(cfg, progress)``,
    ``build(cfg, specimen, dt)`` and ``from_checkpoint(path, cfg, specimen_path)``.
    """

    def shapes(self, cfg: BiaxialConfig):
        """The shape table of the specimen, without simulating anything."""
        if cfg.specimen.path:
            return sp.Specimen.load(specimen_path(cfg.specimen.path)).shapes
        s = cfg.specimen
        # fabricate -> pluviate draws its shape table first from default_rng(seed)
        return sp.pentagon_shape_table(64, s.mean_size, tuple(s.size_range), s.aspect_ratio,
                                       np.random.default_rng(s.seed))

    def specimen(self, cfg: BiaxialConfig, progress=None):
        s, m = cfg.specimen, cfg.material
        if s.path:
            return sp.Specimen.load(specimen_path(s.path))
        return sp.fabricate(s.n_particles, delta=s.delta, height_to_width=s.height_to_width,
                            sigma0=cfg.loading.sigma3,
                            consolidation_friction=s.consolidation_friction, seed=s.seed,
                            progress=progress, spread=s.spread, mean_size=s.mean_size,
                            size_range=tuple(s.size_range), aspect_ratio=s.aspect_ratio,
                            density=m.density, normal_stiffness=m.normal_stiffness,
                            friction=m.friction)

    def build(self, cfg: BiaxialConfig, specimen, dt: float | None):
        from dembench.loading import BiaxialTest

        m, ld = cfg.material, cfg.loading
        test = BiaxialTest(specimen, sigma3=ld.sigma3, strain_rate=ld.axial_strain_rate,
                           friction=m.friction, platen_friction=m.platen_friction,
                           normal_stiffness=m.normal_stiffness,
                           stiffness_ratio=m.stiffness_ratio, restitution=m.restitution,
                           local_damping=ld.local_damping or None, lateral=ld.lateral,
                           density_scaling=ld.density_scaling, safety_factor=ld.safety_factor)
        if ld.time_step is not None:
            test.set_time_step(dt)
        return test

    def from_checkpoint(self, path, cfg: BiaxialConfig, specimen_path):
        # the test is rebuilt from the same specimen and configuration (which fixes
        # its reference height, area and angles); the simulation continues from the file
        test = self.build(cfg, sp.Specimen.load(specimen_path), None)
        test.sim = Simulation.from_checkpoint(path)
        return test


def specimen_path(path) -> Path:
    """A specimen file: as given if it exists, else relative to the repository root."""
    p = Path(path)
    if p.exists() or p.is_absolute():
        return p
    return Path(__file__).resolve().parents[1] / p


def save_checkpoint(test, path):
    test.save_checkpoint(path)


# --------------------------------------------------------------------------- the run

def config_yaml(cfg: BiaxialConfig) -> str:
    from omegaconf import OmegaConf

    return OmegaConf.to_yaml(OmegaConf.structured(cfg))


def load_config(path) -> BiaxialConfig:
    """The stored resolved configuration of a run directory, checked against the schema."""
    from omegaconf import OmegaConf

    stored = OmegaConf.load(path)
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(BiaxialConfig), stored))


def validate(cfg: BiaxialConfig, factory) -> float:
    """All checks that come before simulating; returns the time step to use."""
    check_ranges(cfg)
    shapes = factory.shapes(cfg)
    return check_time_step(cfg, critical_time_step(shapes, cfg.material, cfg.loading))


def _schedule(cfg: BiaxialConfig, dt: float):
    """(steps per frame, number of frames) so that n_frames frames span the final strain."""
    total = cfg.loading.final_axial_strain / (cfg.loading.axial_strain_rate * dt)
    frame_every = max(1, int(round(total / cfg.output.n_frames)))
    return frame_every, cfg.output.n_frames


class _Kill(Exception):
    """Raised by the test hook ``kill_after_frames`` to stand in for a killed process."""


def run_experiment(cfg: BiaxialConfig, out_dir, factory=None, progress=None,
                   kill_after_frames: int | None = None) -> dict:
    """Run (or, with ``cfg.resume``, continue) the experiment in ``out_dir``; returns the summary."""
    factory = LoadingFactory() if factory is None else factory
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    resume = cfg.resume is not None
    if resume:
        out = Path(cfg.resume)
        if not (out / "status.json").exists() or not (out / CHECKPOINT).exists():
            raise FileNotFoundError(f"resume={out}: no status.json and {CHECKPOINT} there; the "
                                    f"run stopped before its first checkpoint (or this is not "
                                    f"a biaxial run directory): start it anew")
        cfg = load_config(out / "config.yaml")
        cfg.resume = None
    dt = validate(cfg, factory)
    progress = cfg.output.progress if progress is None else progress
    text = config_yaml(cfg)
    attrs = {"experiment": cfg.name}
    status_path = out / "status.json"
    t_start = time.perf_counter()

    if resume:
        status = json.loads(status_path.read_text())
        if status.get("done"):
            _analyse(out, cfg, progress)   # idempotent: redone only if missing or outdated
            return status["summary"]
        test = factory.from_checkpoint(out / CHECKPOINT, cfg, out / "specimen.nc")
        step = int(test.sim.step)
        static = test.static()
        n_keep = frames_through_step(out / "global.nc", step)
        frame_every, n_frames = status["frame_every"], status["n_frames"]
        step0 = status["step0"]
        if n_keep < 1 or step != step0 + (n_keep - 1) * frame_every:
            raise RuntimeError(f"{out}: checkpoint at step {step} does not match the stored "
                               f"frames (frame 0 at step {step0}, every {frame_every} steps, "
                               f"{n_keep} frames up to it)")
        ref_d = json.loads((out / "reference.json").read_text())
        reference = Reference(ref_d["area"], ref_d["height"], ref_d["void_ratio"],
                              np.asarray(static["initial_angle"], dtype=np.float64))
        series = SeriesWriter.reopen(out / "global.nc", n_keep)
        traj = TrajectoryWriter.reopen(out / "trajectory.nc", n_keep) \
            if cfg.output.trajectory else None
        rec = _recording(cfg, out, static, replay=n_keep)
        wall_before = float(status.get("wall_time", 0.0))
        k0 = n_keep
    else:
        write_text_atomic(out / "config.yaml", text)
        specimen = factory.specimen(cfg, progress)
        if hasattr(specimen, "save") and not (out / "specimen.nc").exists():
            specimen.save(out / "specimen.nc")
        test = factory.build(cfg, specimen, dt if cfg.loading.time_step is not None else None)
        static = test.static()
        frame = test.frame()
        reference = Reference.from_frame(frame, static)
        write_json_atomic(out / "reference.json", reference.to_dict())
        frame_every, n_frames = _schedule(cfg, float(test.sim.dt))
        step0 = int(frame["step"])
        series = SeriesWriter.create(out / "global.nc", UNITS, config=text, attrs=attrs,
                                     overwrite=True)
        traj = TrajectoryWriter.create(out / "trajectory.nc", static, config=text, attrs=attrs,
                                       overwrite=True) if cfg.output.trajectory else None
        rec = _recording(cfg, out, static)
        _emit(frame, static, reference, 0, series, traj, rec)
        status = dict(frame_every=frame_every, n_frames=n_frames, step0=step0,
                      n_particles=int(static["shape_index"].shape[0]), dt=float(test.sim.dt),
                      version=__version__, done=False)
        _checkpoint(test, out, status, 0, step0, 0.0)
        wall_before = 0.0
        k0 = 1

    n = int(static["shape_index"].shape[0])
    t_loop = time.perf_counter()
    total_steps = n_frames * frame_every
    steps_this_session = 0
    bar = _bar(progress, total_steps, (k0 - 1) * frame_every)
    try:
        for k in range(k0, n_frames + 1):
            test.run(frame_every, progress=False)
            steps_this_session += frame_every
            frame = test.frame()
            m = _emit(frame, static, reference, k, series, traj, rec)
            if k % cfg.output.checkpoint_every == 0 or k == n_frames:
                _checkpoint(test, out, status, k, int(frame["step"]),
                            wall_before + time.perf_counter() - t_start)
            if bar is not None:
                bar.update(frame_every)
                bar.set_postfix(ratio=f"{m['stress_ratio']:.3f}",
                                eps_a=f"{m['axial_strain']:.4f}", refresh=False)
            if kill_after_frames is not None and k - k0 + 1 >= kill_after_frames:
                raise _Kill(f"killed after frame {k}")
    finally:
        if bar is not None:
            bar.close()
        for w in (series, traj, rec):
            if w is not None:
                w.close()

    wall = time.perf_counter() - t_start
    summary = _summary(out, n, wall, wall_before + wall, steps_this_session,
                       time.perf_counter() - t_loop)
    if cfg.output.figure:
        _figure(out, cfg)
    _analyse(out, cfg, progress)
    status.update(done=True, wall_time=wall_before + wall, summary=summary)
    write_json_atomic(status_path, status)
    return summary


def _analyse(out, cfg, progress):
    """The run analysis (dembench.measure.analysis): local.nc, figure and recording with bands."""
    if cfg.output.analysis and cfg.output.trajectory:
        from dembench.measure.analysis import analyse_run

        analyse_run(out, progress=progress, figure=cfg.output.figure, recording=cfg.output.recording,
                    record_every=cfg.output.record_every, rotation_range=cfg.output.rotation_range)


def _emit(frame, static, reference, k, series, traj, rec):
    m = global_measures(frame, static, reference)
    series.append(dict(m, step=frame["step"], time=frame["time"]))
    if traj is not None:
        traj.append(frame)
    if rec is not None:
        rec.log(k, frame, m)
    return m


def _checkpoint(test, out, status, k, step, wall):
    save_checkpoint(test, out / CHECKPOINT)
    status.update(checkpoint_frame=k, checkpoint_step=step, wall_time=wall)
    write_json_atomic(out / "status.json", status)


def _recording(cfg, out, static, replay: int = 0):
    if not cfg.output.recording:
        return None
    from dembench.viz.recording import Recording

    rec = Recording(out / "run.rrd", static, every=cfg.output.record_every,
                    rotation_range=cfg.output.rotation_range, recording_id=out.resolve().name)
    if replay:
        # A resumed run writes the recording anew: the stored frames first.
        with open_series(out / "global.nc") as gs:
            rows = {name: gs[name].values[:replay] for name in gs.data_vars}
        if not cfg.output.trajectory:
            raise RuntimeError("output.recording on resume needs output.trajectory (the "
                               "stored frames are replayed from trajectory.nc)")
        with open_trajectory(out / "trajectory.nc") as ds:
            for k in range(0, replay, cfg.output.record_every):
                rec.log(k, read_frame(ds, k), {name: v[k] for name, v in rows.items()})
    return rec


def _bar(progress, total, initial):
    from tqdm import tqdm

    disable = None if progress is None else not progress   # None: only on a terminal
    return tqdm(total=total, initial=initial, unit="step", mininterval=1.0, disable=disable,
                dynamic_ncols=True, desc="biaxial")


def _summary(out, n, wall, wall_total, steps, loop_time):
    with open_series(out / "global.nc") as gs:
        ea = gs["axial_strain"].values
        ratio = gs["stress_ratio"].values
        ev = gs["volumetric_strain"].values
        e = gs["void_ratio_direct"].values
        inertial = gs["inertial_number"].values
    ok = np.isfinite(ratio)
    steady = ea >= 0.8 * float(np.nanmax(ea)) if ea.size else ok
    pick = ok & steady
    return dict(
        peak_stress_ratio=float(np.nanmax(ratio)) if ok.any() else math.nan,
        peak_axial_strain=float(ea[np.nanargmax(ratio)]) if ok.any() else math.nan,
        steady_stress_ratio=float(np.mean(ratio[pick])) if pick.any() else math.nan,
        final_axial_strain=float(ea[-1]), final_volumetric_strain=float(ev[-1]),
        final_void_ratio=float(e[-1]), initial_void_ratio=float(e[0]),
        inertial_number=float(np.nanmax(inertial)) if np.isfinite(inertial).any() else math.nan,
        n_particles=n, n_frames=int(ea.size), wall_time=float(wall),
        wall_time_total=float(wall_total),
        shear_wall_time=float(loop_time),
        particle_steps_per_second=float(n * steps / loop_time) if loop_time > 0 and steps
        else math.nan)


def summary_line(s: dict, out) -> str:
    return (f"biaxial: {s['n_particles']} particles, peak stress ratio "
            f"{s['peak_stress_ratio']:.3f} at eps_a {100 * s['peak_axial_strain']:.2f} %, "
            f"steady {s['steady_stress_ratio']:.3f}, final eps_v "
            f"{100 * s['final_volumetric_strain']:+.2f} % (compression +) at eps_a "
            f"{100 * s['final_axial_strain']:.2f} %, e {s['initial_void_ratio']:.3f} -> "
            f"{s['final_void_ratio']:.3f}; wall {s['wall_time']:.1f} s, of which shearing "
            f"{s['shear_wall_time']:.1f} s ({s['particle_steps_per_second'] / 1e6:.3f} M "
            f"particle-steps/s); outputs in {out}")


def _figure(out, cfg):
    from dembench.viz.biaxial_figure import biaxial_figure

    if not cfg.output.trajectory:
        return
    with open_series(out / "global.nc") as gs, open_trajectory(out / "trajectory.nc") as ds:
        series = {k: gs[k].values for k in ("axial_strain", "stress_ratio", "volumetric_strain")}
        biaxial_figure(series, read_frame(ds, -1), read_static(ds), out / "biaxial.png",
                       title=f"biaxial test, sigma3 = {cfg.loading.sigma3 / 1e3:g} kPa, "
                             f"delta = {cfg.specimen.delta:g} deg")


# --------------------------------------------------------------------------- Hydra entry point

def _run_dir(resume, default):
    return resume if resume not in (None, "None", "null", "") else default


def main():
    import hydra
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    register()
    if not OmegaConf.has_resolver("dembench_run_dir"):
        OmegaConf.register_new_resolver("dembench_run_dir", _run_dir)

    @hydra.main(version_base="1.3", config_path="../conf", config_name="biaxial")
    def _main(dcfg) -> None:
        cfg: BiaxialConfig = to_config(dcfg)
        if cfg.resume is not None:
            extra = [o for o in HydraConfig.get().overrides.task
                     if not o.startswith(("resume=", "output.progress="))]
            if extra:
                raise ConfigError(f"resume={cfg.resume}: the run continues with its stored "
                                  f"config.yaml; other overrides are not allowed ({extra})")
        out = Path(HydraConfig.get().runtime.output_dir)
        # on resume the stored config is used; only output.progress may be given anew
        summary = run_experiment(cfg, out, progress=cfg.output.progress)
        log.info(summary_line(summary, cfg.resume or out))   # console and the run's log file

    _main()


if __name__ == "__main__":
    main()
