"""Biaxial compression of a pentagon specimen at constant sigma3 (the paper's Fig. 4/5 runs).

    python experiments/biaxial.py                                   # conf/biaxial.yaml
    python experiments/biaxial.py specimen=paper_c loading.sigma3=100e3
    python experiments/biaxial.py specimen.path=null specimen.n_particles=4500
    python experiments/biaxial.py resume=outputs/biaxial/2026-12-13_04-00-00_4711   # continue it
    python experiments/biaxial.py hydra.run.dir=runs/a overwrite=true   # replace the run in runs/a

The run folder (Hydra's, or the one given by ``resume``) receives:

    config.yaml      the full resolved configuration, as simulated (also in every .nc file)
    specimen.nc      the specimen the test started from (dembench.specimen.Specimen)
    trajectory.nc    per-frame particle states, contacts and outline (dembench.io)
    global.nc        per-frame global measures with units (dembench.measure.global_measures)
    checkpoint.npz   the latest checkpoint (every output.checkpoint_every frames), and
    checkpoint.prev.npz  the one before it (dembench.io.checkpoint)
    run.rrd          rerun recording (every output.record_every-th frame)
    biaxial.png      stress ratio and volumetric strain vs axial strain, deformed specimen
    status.json      progress: last checkpointed frame and step, wall time, done or not
    biaxial.log      the log of every session of the run
    .hydra/          Hydra's record of the command that started the run (never rewritten)

A run folder belongs to one run (docs/runs.md):

* an exclusive lock (``dembench.io.RunLock``) is taken before any file in it is
  opened; a second process is refused, naming the holder, and touches nothing;
* a folder that holds a started or finished run is not reused unless
  ``overwrite=true`` (which deletes that run's files);
* ``resume=<run dir>`` continues from the newest complete checkpoint, after
  checking that config.yaml is still the configuration the run started with
  (its digest is stored in the checkpoints and the files); frames after the
  checkpoint are recomputed, so the finished run is bitwise the one an unbroken
  run gives; .hydra/ keeps the record of the original command.

Everything is checked before anything is simulated or written: the configuration
ranges, the specimen file against the configuration, the time step, and a first
estimate of the run time. The run time is then predicted from the cost of the
first steps of a throw-away copy of the test (:func:`measure_throughput`),
printed, and refused beyond ``max_predicted_days``. The loop
is frame by frame: advance ``frame_every`` steps, measure, append to the files
(synced each frame); the last frame advances exactly to the final axial strain.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import os
import shutil
import sys
import time
import uuid
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _config import (MIN_STEPS_PER_FRAME, BiaxialConfig, ConfigError, Throughput,  # noqa: E402
                     check_predicted_time, check_ranges, check_time_step, duration_text,
                     register, resolve_specimen, to_config)

from dembench import __version__  # noqa: E402
from dembench.io import (RunFileError, RunLock, SeriesWriter, TrajectoryWriter,  # noqa: E402
                         config_differences, config_digest, frame_steps, open_series,
                         open_trajectory, read_frame, read_static, sizes, write_json_atomic,
                         write_text_atomic)
from dembench.io.checkpoint import CHECKPOINT, NAMES as CHECKPOINTS, checkpoints, \
    write_checkpoint  # noqa: E402
from dembench.io.runfolder import describe_holder, file_digest  # noqa: E402
from dembench.measure.global_measures import UNITS, Reference, global_measures  # noqa: E402

log = logging.getLogger("biaxial")

#: what marks a folder as holding a started (or finished) run
STARTED = ("status.json", "config.yaml", "specimen.nc", "global.nc", "trajectory.nc") + CHECKPOINTS
#: the files of a run, deleted by overwrite=true (nothing else in the folder is touched)
RUN_FILES = STARTED + ("reference.json", "run.rrd", "biaxial.png", "biaxial.log", "local.nc",
                       "analysis.json")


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


def specimen_path(path) -> Path:
    """A specimen file: as given if it exists, else relative to the repository root."""
    p = Path(path)
    if p.exists() or p.is_absolute():
        return p
    return Path(__file__).resolve().parents[1] / p


def specimen_file_values(sp) -> dict:
    """The ``specimen.*`` values a specimen file fixes (None: the file does not record it)."""
    a = sp.attrs
    size = [float(a["size_min"]), float(a["size_max"])] \
        if "size_min" in a and "size_max" in a else None
    out = dict(n_particles=sp.n, height_to_width=a.get("height_to_width"),
               delta=a.get("delta"), spread=a.get("spread"),
               mean_size=a.get("mean_size", sp.mean_size), size_range=size,
               aspect_ratio=a.get("aspect_ratio"),
               consolidation_friction=a.get("consolidation_friction"), seed=a.get("seed"),
               normal_stiffness=a.get("normal_stiffness"))
    return {k: (v.item() if hasattr(v, "item") else v) for k, v in out.items()}


class LoadingFactory:
    """Builds the test from ``dembench.specimen`` and ``dembench.loading.BiaxialTest``.

    Tests replace a method to inject faults or to check that nothing is simulated.
    """

    def load(self, cfg: BiaxialConfig):
        """The specimen file of ``cfg.specimen.path`` (None: fabricate); ConfigError if unusable."""
        if not cfg.specimen.path:
            return None
        from dembench.specimen import Specimen

        p = specimen_path(cfg.specimen.path)
        try:
            return Specimen.load(p)
        except Exception as exc:   # any failure to read it is the parameter's fault
            why = "no such file" if not p.exists() else f"{type(exc).__name__}: {exc}"
            raise ConfigError(f"invalid configuration:\n  specimen.path = "
                              f"{cfg.specimen.path!r} ({p}): cannot be loaded ({why}); give a "
                              f"file written by dembench.specimen.Specimen.save (e.g. "
                              f"data/specimen_1500_delta0.nc; relative paths are taken from "
                              f"the working directory, else from the repository root), or "
                              f"null to fabricate one") from None

    def shapes(self, cfg: BiaxialConfig, loaded):
        """The shape table of the specimen, without simulating anything."""
        if loaded is not None:
            return loaded.shapes
        from dembench.specimen import pentagon_shape_table

        s = cfg.specimen
        # fabricate -> pluviate draws its shape table first from default_rng(seed)
        return pentagon_shape_table(64, s.mean_size, tuple(s.size_range), s.aspect_ratio,
                                    np.random.default_rng(s.seed))

    def specimen(self, cfg: BiaxialConfig, loaded, progress=None):
        """The specimen the test starts from: the loaded one with ``material.density``, or a new one."""
        m = cfg.material
        if loaded is not None:
            loaded.density = np.full(loaded.n, float(m.density))
            return loaded
        from dembench.specimen import fabricate

        s = cfg.specimen
        return fabricate(s.n_particles, delta=s.delta, height_to_width=s.height_to_width,
                         sigma0=cfg.loading.sigma3,
                         consolidation_friction=s.consolidation_friction, seed=s.seed,
                         progress=progress, spread=s.spread, mean_size=s.mean_size,
                         size_range=tuple(s.size_range), aspect_ratio=s.aspect_ratio,
                         density=m.density, normal_stiffness=m.normal_stiffness,
                         friction=m.friction)

    def build(self, cfg: BiaxialConfig, specimen, dt: float | None):
        """The test on ``specimen``; ``dt`` replaces the default step (``loading.time_step``)."""
        from dembench.loading import BiaxialTest

        m, ld = cfg.material, cfg.loading
        test = BiaxialTest(specimen, sigma3=ld.sigma3, strain_rate=ld.strain_rate(),
                           friction=m.friction, platen_friction=m.platen_friction,
                           normal_stiffness=m.normal_stiffness,
                           stiffness_ratio=m.stiffness_ratio, restitution=m.restitution,
                           local_damping=ld.local_damping or None, lateral=ld.lateral,
                           density_scaling=ld.density_scaling, safety_factor=ld.safety_factor,
                           perturbation=ld.perturbation, perturbation_seed=ld.perturbation_seed)
        if dt is not None:
            test.set_time_step(dt)
        return test

    def from_checkpoint(self, path, cfg: BiaxialConfig, specimen_file, dt: float | None):
        """The test rebuilt from the run's specimen and configuration, its simulation from ``path``.

        The specimen and the configuration fix the test's reference height, area,
        angles and platen ramp; the checkpoint holds everything that evolves.
        """
        from dembench.engine import Simulation
        from dembench.specimen import Specimen

        test = self.build(cfg, Specimen.load(specimen_file), dt)
        test.sim = Simulation.from_checkpoint(path)
        return test

    def save_checkpoint(self, test, path):
        test.sim.save_checkpoint(path)


# --------------------------------------------------------------------------- configuration

def config_yaml(cfg: BiaxialConfig) -> str:
    from omegaconf import OmegaConf

    return OmegaConf.to_yaml(OmegaConf.structured(cfg))


def load_config(path) -> BiaxialConfig:
    """The stored resolved configuration of a run directory, checked against the schema."""
    from omegaconf import OmegaConf

    stored = OmegaConf.load(path)
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(BiaxialConfig), stored))


def validate(cfg: BiaxialConfig, factory=None, loaded=None) -> float:
    """Every check that comes before simulating (``cfg.specimen`` and a null
    ``cfg.loading.axial_strain_rate`` are resolved in place, so config.yaml records them).

    Returns the time step to use. ``loaded`` is the specimen file if already loaded.
    """
    factory = LoadingFactory() if factory is None else factory
    check_ranges(cfg)           # the keys given, before the specimen file is read
    cfg.loading.axial_strain_rate = cfg.loading.strain_rate()
    if loaded is None:
        loaded = factory.load(cfg)
    resolve_specimen(cfg, None if loaded is None else specimen_file_values(loaded),
                     cfg.specimen.path)
    check_ranges(cfg)           # and with the file's values
    dt = check_time_step(cfg, critical_time_step(factory.shapes(cfg, loaded), cfg.material,
                                                 cfg.loading))
    # a first estimate, before a specimen is fabricated: the specimen's contact network
    # shortens the step (by ~2 for the shipped one), so this bound errs on the kind side
    check_predicted_time(cfg, cfg.specimen.n_particles,
                         math.ceil(cfg.loading.final_axial_strain
                                   / (cfg.loading.strain_rate() * dt)))
    return dt


#: the start-up measurement of the step's cost: steps not timed (compilation, first
#: neighbour list), then at least this many timed steps and this many wall seconds
PROBE_WARMUP_STEPS = 20
PROBE_MIN_STEPS = 100
PROBE_SECONDS = 3.0
#: ... but never more than this fraction of the run (short runs stay short)
PROBE_MAX_FRACTION = 0.02


def measure_throughput(factory, cfg: BiaxialConfig, specimen, dt: float | None,
                       n_steps: int) -> Throughput:
    """Time the first steps and a frame of a throw-away copy of the test.

    The copy is built by ``factory.build`` from the same specimen and settings,
    so it costs what the run's own steps cost on this machine, under its present
    load; the run itself starts from its untouched state, so its numbers do not
    depend on the measurement. ``n_steps``: the run's steps, which bound the
    probe's (:data:`PROBE_MAX_FRACTION`). The machine's speed drifts by ~10 %
    over minutes (measured 2026-12-21), which bounds what a probe can foresee.
    """
    probe = factory.build(cfg, specimen, dt)
    limit = max(10, int(PROBE_MAX_FRACTION * n_steps))
    probe.run(min(PROBE_WARMUP_STEPS, limit), progress=False)
    static, frame = probe.static(), probe.frame()
    reference = Reference.from_frame(frame, static)
    global_measures(frame, static, reference)              # compiled (or loaded) here
    steps, chunk = 0, 10
    wall0, cpu0 = time.perf_counter(), time.process_time()
    while steps < limit and (steps < PROBE_MIN_STEPS
                             or time.perf_counter() - wall0 < PROBE_SECONDS):
        n = min(chunk, limit - steps)
        probe.run(n, progress=False)
        steps += n
        chunk = min(2 * chunk, 200)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    frame_wall, frame_cpu = time.perf_counter(), time.process_time()
    global_measures(probe.frame(), static, reference)
    frame_wall, frame_cpu = time.perf_counter() - frame_wall, time.process_time() - frame_cpu
    return Throughput(int(specimen.n), steps, max(wall, 1e-9) / steps, max(cpu, 1e-9) / steps,
                      frame_wall, frame_cpu)


def _differences(stored_text: str, text: str) -> str:
    import yaml

    diff = config_differences(yaml.safe_load(stored_text), yaml.safe_load(text))
    return ", ".join(f"{k}: {a!r} -> {b!r}" for k, a, b in diff)


# --------------------------------------------------------------------------- the run

class _Kill(Exception):
    """Raised by the test hook ``kill_after_frames`` to stand in for a killed process."""


def run_experiment(cfg: BiaxialConfig, out_dir, factory=None, progress=None,
                   kill_after_frames: int | None = None, hydra_record: dict | None = None) -> dict:
    """Run (or, with ``cfg.resume``, continue) the experiment in ``out_dir``; returns the summary.

    ``hydra_record`` ({file name: YAML text}) is written to ``.hydra/`` of a new
    run, after the folder is locked. Faults raise ConfigError (a configuration
    value), RunFileError (a file: which, what happened, what to do) or
    RunFolderBusy (another process holds the folder).
    """
    factory = LoadingFactory() if factory is None else factory
    cfg = copy.deepcopy(cfg)      # it is resolved (specimen keys filled in) in place
    out = Path(cfg.resume if cfg.resume is not None else out_dir)
    if cfg.resume is not None and not out.is_dir():
        raise RunFileError(out, "is not a directory", "Give resume= the folder of the run to "
                                                      "continue")
    with RunLock(out) as lock, _log_file(out):
        if lock.stale:
            log.warning("%s: the previous holder of this folder (%s) ended without releasing it "
                        "(it was killed or crashed)", out, describe_holder(lock.stale))
        run = _Run(out, factory, progress, kill_after_frames)
        if cfg.resume is not None:
            return run.resume()
        return run.start(cfg, hydra_record)


class _log_file:
    """The run folder's biaxial.log receives the log while the run holds the folder."""

    def __init__(self, out):
        self.out = Path(out)
        self.handler = None

    def __enter__(self):
        self.handler = logging.FileHandler(self.out / "biaxial.log", mode="a", delay=True)
        self.handler.setFormatter(logging.Formatter("[%(asctime)s][%(levelname)s] %(message)s"))
        log.addHandler(self.handler)
        if log.getEffectiveLevel() > logging.INFO:
            log.setLevel(logging.INFO)
        return self

    def __exit__(self, *exc):
        log.removeHandler(self.handler)
        self.handler.close()


class _Run:
    def __init__(self, out: Path, factory, progress, kill_after_frames):
        self.out, self.factory = out, factory
        self.progress_arg, self.kill_after_frames = progress, kill_after_frames

    # ------------------------------------------------------------------ a new run

    def start(self, cfg: BiaxialConfig, hydra_record) -> dict:
        out = self.out
        self._refuse_started(cfg.overwrite)
        check_ranges(cfg)
        loaded = self.factory.load(cfg)
        dt = validate(cfg, self.factory, loaded)
        self.cfg = cfg
        self.progress = cfg.output.progress if self.progress_arg is None else self.progress_arg
        specimen = self.factory.specimen(cfg, loaded, self.progress)
        step = dt if cfg.loading.time_step is not None else None
        test = self.factory.build(cfg, specimen, step)
        frame_every, n_frames, total = _schedule(cfg, test)
        throughput = measure_throughput(self.factory, cfg, specimen, step, total)
        prediction = check_predicted_time(cfg, specimen.n, total, throughput, n_frames)
        predicted_wall, predicted_cpu = throughput.seconds(specimen.n, total, n_frames)

        # nothing was written before this point
        if cfg.overwrite:
            self._delete_run_files(keep_hydra=bool(hydra_record))
        log.info("%s: %s", out, prediction)
        if hydra_record:
            (out / ".hydra").mkdir(exist_ok=True)
            for name, text in hydra_record.items():
                write_text_atomic(out / ".hydra" / name, text)
        self.text = config_yaml(cfg)
        self.digest = config_digest(self.text)
        self.run_id = uuid.uuid4().hex
        self.series = self.traj = self.rec = None
        self.test, self.static = test, test.static()
        self.status = dict(run_id=self.run_id, config_sha256=self.digest,
                           frame_every=frame_every, n_frames=n_frames,
                           n_particles=int(specimen.n), dt=float(test.sim.dt),
                           predicted_steps=int(total),
                           predicted_time=predicted_wall, predicted_cpu_time=predicted_cpu,
                           version=__version__, done=False)
        self.wall_before = self.cpu_before = 0.0
        self.t_start, self.cpu_start = time.perf_counter(), time.process_time()
        try:
            self._first_frame(specimen)
        except (RunFileError, OSError) as exc:
            for w in (self.series, self.traj, self.rec):
                if w is not None:
                    w.close()
            path, what, todo = (exc.path, exc.what, exc.todo + ", then") \
                if isinstance(exc, RunFileError) else \
                (exc.filename or out, f"writing failed ({exc})", "Free space, then")
            raise RunFileError(path, what, f"The run stopped before its first checkpoint. "
                                           f"{todo} start it again with overwrite=true") from exc
        return self._loop(1)

    def _first_frame(self, specimen):
        out, cfg = self.out, self.cfg
        write_text_atomic(out / "config.yaml", self.text)
        specimen.save(out / "specimen.nc")
        self.status["specimen_sha256"] = file_digest(out / "specimen.nc")
        frame = self.test.frame()
        self.reference = Reference.from_frame(frame, self.static)
        write_json_atomic(out / "reference.json", self.reference.to_dict())
        self.status["step0"] = int(frame.step)
        attrs = self._attrs()
        self.series = SeriesWriter.create(out / "global.nc", UNITS, config=self.text, attrs=attrs)
        if cfg.output.trajectory:
            self.traj = TrajectoryWriter.create(out / "trajectory.nc", self.static,
                                                config=self.text, attrs=attrs)
        self.rec = self._recording(self.static)
        self._emit(frame, 0)
        self._checkpoint(0, int(frame.step))

    def _refuse_started(self, overwrite: bool):
        found = [n for n in STARTED if (self.out / n).exists()]
        if not found or overwrite:
            return
        state = "a started run"
        try:
            st = json.loads((self.out / "status.json").read_text())
            state = ("a finished run" if st.get("done") else
                     f"a started run (checkpoint at frame {st.get('checkpoint_frame')} of "
                     f"{st.get('n_frames')})")
        except (OSError, ValueError):
            pass
        raise RunFileError(self.out, f"holds {state} ({', '.join(found)}); nothing in it was "
                                     f"touched",
                           f"Continue it with resume={self.out}, give this run another folder "
                           f"(hydra.run.dir=...), or replace it with overwrite=true")

    def _delete_run_files(self, keep_hydra: bool):
        """overwrite=true: the old run's files go; its log is kept as biaxial.log.prev."""
        for name in RUN_FILES:
            if name != "biaxial.log":
                (self.out / name).unlink(missing_ok=True)
        for p in self.out.glob("*.tmp"):
            p.unlink()
        for handler in log.handlers:         # reopened on the next line, in the new file
            if isinstance(handler, logging.FileHandler) \
                    and Path(handler.baseFilename) == (self.out / "biaxial.log").resolve():
                handler.close()
        if (self.out / "biaxial.log").exists():
            os.replace(self.out / "biaxial.log", self.out / "biaxial.log.prev")
        if not keep_hydra:                   # a run through the API: no record of its own
            shutil.rmtree(self.out / ".hydra", ignore_errors=True)

    # ------------------------------------------------------------------ resume

    def resume(self) -> dict:
        out = self.out
        cfg_path = out / "config.yaml"
        try:
            cfg = load_config(cfg_path)
        except FileNotFoundError:
            raise RunFileError(cfg_path, "does not exist: this is not the folder of a biaxial "
                                         "run, or the run stopped before it started",
                               "Check the path given to resume=, or start the run anew") \
                from None
        except Exception as exc:
            raise RunFileError(cfg_path, f"cannot be read as the run's configuration "
                                         f"({type(exc).__name__}: {exc})",
                               "Restore it: the configuration the run started with is the "
                               "'config' attribute of global.nc and trajectory.nc") from None
        self.cfg = cfg
        self.text = config_yaml(cfg)
        self.digest = config_digest(self.text)
        self.progress = cfg.output.progress if self.progress_arg is None else self.progress_arg

        found = checkpoints(out)
        usable = [c for c in found if c[2] is None]
        if not usable:
            n = self._frames_on_disk()
            if not found:
                what = ("holds no checkpoint: the run stopped before its first one" if n <= 1
                        else f"holds no checkpoint although {n} frames are on disk (the "
                             f"checkpoint files were deleted or moved)")
                raise RunFileError(out, what, "Put the checkpoint files back, or start the run "
                                              "anew: the same command with overwrite=true")
            raise RunFileError(found[0][0], "; ".join(f"{p.name} {why}" for p, _, why in found)
                               + f"; no usable checkpoint is left ({n} frames on disk)",
                               "Start the run anew: the same command with overwrite=true")
        newest = usable[0][1]
        if newest.get("config_sha256") != self.digest:
            raise ConfigError(f"resume={out}: config.yaml is not the configuration this run "
                              f"started with (changed: "
                              f"{_differences(newest['config'], self.text)}); a resumed run "
                              f"continues with the configuration of its checkpoint. Restore "
                              f"config.yaml (the original is the 'config' attribute of "
                              f"global.nc), or start a new run with the new values")
        status = self._read_status()
        if status is not None and status.get("done") \
                and status.get("config_sha256") == self.digest:
            log.info("%s: the run is finished; nothing to simulate", out)
            _analyse(out, cfg, self.progress)   # idempotent: redone only if missing or outdated
            return status["summary"]

        steps = self._stored_steps()
        chosen = None
        for path, rec, _ in usable:
            k = int(rec["frame"])
            if k < len(steps) and int(steps[k]) == int(rec["step"]):
                chosen = (path, rec)
                break
            log.warning("%s: at frame %d (step %d) does not match the frames stored (%d complete, "
                        "frame %d at step %s); not used", path, k, rec["step"], len(steps), k,
                        steps[k] if k < len(steps) else "-")
        if chosen is None:
            raise RunFileError(out, "no checkpoint matches the frames stored in global.nc and "
                                    "trajectory.nc", "Start the run anew with overwrite=true")
        path, rec = chosen
        for p, _, why in found:
            if why is not None:
                log.warning("%s %s; resuming from %s (frame %d)", p, why, path.name, rec["frame"])
        if path.name != CHECKPOINT:
            log.warning("%s: resuming from %s at frame %d; the frames after it are recomputed",
                        out, path.name, rec["frame"])
        self.status = status if status is not None else {}
        self.status.update({k: rec[k] for k in ("run_id", "config_sha256", "frame_every",
                                                "n_frames", "step0", "n_particles", "dt",
                                                "predicted_steps")})
        self.status.update(done=False, version=__version__)
        self.run_id = rec["run_id"]
        dt = rec["dt"] if cfg.loading.time_step is not None else None
        self._check_specimen_file(rec)
        try:
            test = self.factory.from_checkpoint(path, cfg, out / "specimen.nc", dt)
        except Exception as exc:
            raise RunFileError(path, f"cannot be loaded ({type(exc).__name__}: {exc})",
                               "Start the run anew with overwrite=true") from exc
        self.test = test
        self.static = test.static()
        try:
            ref_d = json.loads((out / "reference.json").read_text())
        except (OSError, ValueError) as exc:
            raise RunFileError(out / "reference.json", f"cannot be read ({type(exc).__name__}: "
                                                       f"{exc})",
                               "Restore it, or start the run anew with overwrite=true") from None
        self.reference = Reference(ref_d["area"], ref_d["height"], ref_d["void_ratio"],
                                   np.asarray(self.static["initial_angle"], dtype=np.float64))
        n_keep = int(rec["frame"]) + 1
        self.series = SeriesWriter.reopen(out / "global.nc", n_keep)
        self.traj = TrajectoryWriter.reopen(out / "trajectory.nc", n_keep) \
            if cfg.output.trajectory else None
        self.rec = self._recording(self.static, replay=n_keep)
        self.wall_before = float(rec.get("wall_time", 0.0))
        self.cpu_before = float(rec.get("cpu_time", 0.0))
        self.t_start, self.cpu_start = time.perf_counter(), time.process_time()
        log.info("%s: resumed at frame %d (step %d) from %s", out, rec["frame"], rec["step"],
                 path.name)
        return self._loop(n_keep)

    def _check_specimen_file(self, rec):
        """The test is rebuilt from specimen.nc: it must be the file the run started from."""
        path = self.out / "specimen.nc"
        try:
            digest = file_digest(path)
        except OSError as exc:
            raise RunFileError(path, f"cannot be read ({exc.strerror or exc})",
                               "Restore it, or start the run anew with overwrite=true") from None
        if rec.get("specimen_sha256") not in (None, digest):
            raise RunFileError(path, "is not the specimen this run started from (its sha256 "
                                     "differs from the one in the checkpoint)",
                               "Restore the run's own specimen.nc, or start the run anew "
                               "with overwrite=true")
        self.status["specimen_sha256"] = digest

    def _read_status(self):
        p = self.out / "status.json"
        try:
            return json.loads(p.read_text())
        except FileNotFoundError:
            log.warning("%s: missing; rebuilt from the checkpoint", p)
        except (OSError, ValueError) as exc:
            log.warning("%s: unreadable (%s: %s); rebuilt from the checkpoint", p,
                        type(exc).__name__, exc)
        return None

    def _stored_steps(self) -> np.ndarray:
        steps = frame_steps(self.out / "global.nc")
        if self.cfg.output.trajectory:
            n = min(len(steps), sizes(self.out / "trajectory.nc")["frame"]) \
                if (self.out / "trajectory.nc").exists() else 0
            steps = steps[:n]
        return steps

    def _frames_on_disk(self) -> int:
        try:
            return len(self._stored_steps())
        except (RunFileError, OSError):
            return 0

    # ------------------------------------------------------------------ the loop

    def _attrs(self):
        return {"experiment": self.cfg.name, "config_sha256": self.digest,
                "run_id": self.run_id}

    def _loop(self, k0: int) -> dict:
        cfg, test, out = self.cfg, self.test, self.out
        frame_every, n_frames = self.status["frame_every"], self.status["n_frames"]
        n = int(self.static["shape_index"].shape[0])
        increment = cfg.loading.strain_rate() * float(test.sim.dt)
        t_loop = time.perf_counter()
        step_start = int(test.sim.step)
        bar = _bar(self.progress, self.status["predicted_steps"], step_start)
        k = k0
        try:
            for k in range(k0, n_frames + 1):
                before = int(test.sim.step)
                if k < n_frames:
                    test.run(frame_every, progress=False)
                else:
                    _run_to_strain(test, cfg.loading.final_axial_strain, increment)
                frame = test.frame()
                m = self._emit(frame, k)
                if k % cfg.output.checkpoint_every == 0 or k == n_frames:
                    self._checkpoint(k, int(frame.step))
                if k == k0:
                    # the rate is measured from here: the first frame carries the compilation
                    rate_clock = (int(test.sim.step), time.perf_counter(), time.process_time())
                elif k in (k0 + 1, k0 + cfg.output.checkpoint_every):
                    self._log_measured_rate(k - k0, int(test.sim.step) - rate_clock[0], n,
                                            *rate_clock[1:])
                if bar is not None:
                    bar.update(int(test.sim.step) - before)
                    bar.set_postfix(ratio=f"{m['stress_ratio']:.3f}",
                                    eps_a=f"{m['axial_strain']:.4f}", refresh=False)
                if self.kill_after_frames is not None and k - k0 + 1 >= self.kill_after_frames:
                    raise _Kill(f"killed after frame {k}")
        except RunFileError as exc:
            ck = self.status.get("checkpoint_frame")
            raise RunFileError(exc.path, exc.what,
                               f"The run stopped at frame {k}; the frames before it and the "
                               f"checkpoint at frame {ck} are on disk. {exc.todo}, then resume "
                               f"with resume={out} (if a file cannot be read then, run anew "
                               f"with overwrite=true)") from exc
        finally:
            if bar is not None:
                bar.close()
            for w in (self.series, self.traj, self.rec):
                if w is not None:
                    w.close()

        wall = time.perf_counter() - self.t_start
        cpu = time.process_time() - self.cpu_start
        steps = int(test.sim.step) - step_start
        summary = _summary(out, n, wall, self.wall_before + wall, steps,
                           time.perf_counter() - t_loop)
        summary.update(cpu_time=cpu, cpu_time_total=self.cpu_before + cpu)
        if cfg.output.figure:
            _figure(out, cfg)
        _analyse(out, cfg, self.progress)
        self.status.update(done=True, wall_time=self.wall_before + wall,
                           cpu_time=self.cpu_before + cpu, summary=summary)
        write_json_atomic(out / "status.json", self.status)
        return summary

    def _log_measured_rate(self, frames, steps, n, wall0, cpu0):
        """The rate of the ``frames`` frames after the first and the time left at it."""
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        if wall <= 0.0 or steps <= 0:
            return
        left = max(self.status["predicted_steps"] - int(self.test.sim.step), 0)
        log.info("%s: %d frame(s) after the first ran at %.3f M particle-steps/s (%.3f M per "
                 "CPU-second): %s left at that rate", self.out, frames, n * steps / wall / 1e6,
                 n * steps / max(cpu, 1e-9) / 1e6, duration_text(left * wall / steps))

    def _emit(self, frame, k):
        m = global_measures(frame, self.static, self.reference)
        self.series.append(dict(m, step=frame.step, time=frame.time))
        if self.traj is not None:
            self.traj.append(frame)
        if self.rec is not None:
            self.rec.log(k, frame, m)
        return m

    def _checkpoint(self, k, step):
        wall = self.wall_before + time.perf_counter() - self.t_start
        cpu = self.cpu_before + time.process_time() - self.cpu_start
        meta = {key: self.status[key] for key in ("run_id", "config_sha256", "frame_every",
                                                  "n_frames", "step0", "n_particles", "dt",
                                                  "predicted_steps", "specimen_sha256")}
        meta.update(frame=k, step=step, wall_time=wall, cpu_time=cpu, config=self.text,
                    version=__version__)
        write_checkpoint(lambda p: self.factory.save_checkpoint(self.test, p), self.out, meta)
        self.status.update(checkpoint_frame=k, checkpoint_step=step, wall_time=wall,
                           cpu_time=cpu)
        write_json_atomic(self.out / "status.json", self.status)

    def _recording(self, static, replay: int = 0):
        cfg, out = self.cfg, self.out
        if not cfg.output.recording:
            return None
        from dembench.viz.recording import Recording

        if replay and not cfg.output.trajectory:
            raise ConfigError("output.recording on resume needs output.trajectory (the stored "
                              "frames are replayed from trajectory.nc)")
        rec = Recording(out / "run.rrd", static, every=cfg.output.record_every,
                        rotation_range=cfg.output.rotation_range, recording_id=self.run_id)
        if replay:
            # A resumed run writes the recording anew: the stored frames first.
            with open_series(out / "global.nc") as gs:
                rows = {name: gs[name].values[:replay] for name in gs.data_vars}
            with open_trajectory(out / "trajectory.nc") as ds:
                for k in range(0, replay, cfg.output.record_every):
                    rec.log(k, read_frame(ds, k), {name: v[k] for name, v in rows.items()})
        return rec


def _schedule(cfg: BiaxialConfig, test):
    """(steps per frame, number of frames, predicted steps to the final strain).

    All frames but the last span ``frame_every`` steps; the last one runs to the
    final strain exactly (:func:`_run_to_strain`), whatever the ramp did.
    """
    final = cfg.loading.final_axial_strain
    total = int(test.steps_for_strain(final))
    n_frames = cfg.output.n_frames
    frame_every = total // n_frames
    if frame_every < MIN_STEPS_PER_FRAME:
        raise ConfigError(f"invalid configuration:\n  output.n_frames = {n_frames}: allowed "
                          f"range [1, {max(1, total // MIN_STEPS_PER_FRAME)}] for this run "
                          f"({total} steps predicted to loading.final_axial_strain; a frame "
                          f"spans at least {MIN_STEPS_PER_FRAME} steps)")
    return frame_every, n_frames, total


def _run_to_strain(test, target: float, increment: float):
    """Advance until the platen gap gives ``target``: target <= strain < target + increment.

    ``increment`` is the strain of one step at full platen speed; while the
    platens still ramp up a step gives less, so the count is re-taken until the
    target is reached.
    """
    while True:
        n = math.ceil((target - test.axial_strain) / increment - 1e-9)
        if n <= 0:
            return
        test.run(n, progress=False)


def _analyse(out, cfg, progress):
    """The run analysis (dembench.measure.analysis): local.nc, figure and recording with bands."""
    if cfg.output.analysis and cfg.output.trajectory:
        from dembench.measure.analysis import analyse_run

        analyse_run(out, progress=progress, figure=cfg.output.figure, recording=cfg.output.recording,
                    record_every=cfg.output.record_every, rotation_range=cfg.output.rotation_range)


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
        # the specimen region's: the definition the e0 search and the band comparison use
        e = gs["void_ratio"].values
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
            f"{s['final_void_ratio']:.3f}; wall {s['wall_time']:.1f} s (CPU "
            f"{s.get('cpu_time', math.nan):.1f} s), of which shearing "
            f"{s['shear_wall_time']:.1f} s ({s['particle_steps_per_second'] / 1e6:.3f} M "
            f"particle-steps/s); outputs in {out}")


def _figure(out, cfg):
    from dembench.viz.biaxial_figure import biaxial_figure

    if not cfg.output.trajectory:
        return
    delta = "unknown" if cfg.specimen.delta is None else f"{cfg.specimen.delta:g} deg"
    with open_series(out / "global.nc") as gs, open_trajectory(out / "trajectory.nc") as ds:
        series = {k: gs[k].values for k in ("axial_strain", "stress_ratio", "volumetric_strain")}
        biaxial_figure(series, read_frame(ds, -1), read_static(ds), out / "biaxial.png",
                       title=f"biaxial test, sigma3 = {cfg.loading.sigma3 / 1e3:g} kPa, "
                             f"delta = {delta}")


# --------------------------------------------------------------------------- Hydra entry point

def _run_dir(resume, default):
    return resume if resume not in (None, "None", "null", "") else default


def _register_resolvers():
    from omegaconf import OmegaConf

    if not OmegaConf.has_resolver("dembench_run_dir"):
        OmegaConf.register_new_resolver("dembench_run_dir", _run_dir)
    if not OmegaConf.has_resolver("dembench_pid"):
        # the launching process: run folders started in the same second stay apart
        OmegaConf.register_new_resolver("dembench_pid", lambda: str(os.getpid()), use_cache=True)


def main():
    import hydra
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    register()
    _register_resolvers()

    @hydra.main(version_base="1.3", config_path="../conf", config_name="biaxial")
    def _main(dcfg) -> None:
        hc = HydraConfig.get()
        cfg: BiaxialConfig = to_config(dcfg)
        if cfg.resume is not None:
            extra = [o for o in hc.overrides.task
                     if not o.startswith(("resume=", "output.progress="))]
            if extra:
                raise ConfigError(f"resume={cfg.resume}: the run continues with its stored "
                                  f"config.yaml; other overrides are not allowed ({extra})")
        out = Path(hc.runtime.output_dir)
        # Hydra's own record (hydra.output_subdir is null, so that Hydra writes nothing
        # before the folder is locked): written by run_experiment for a new run only
        record = {"config.yaml": OmegaConf.to_yaml(dcfg),
                  "overrides.yaml": OmegaConf.to_yaml(list(hc.overrides.task)),
                  "hydra.yaml": OmegaConf.to_yaml(OmegaConf.create({"hydra": hc}))}
        # on resume the stored config is used; only output.progress may be given anew
        summary = run_experiment(cfg, out, progress=cfg.output.progress, hydra_record=record)
        log.info(summary_line(summary, cfg.resume or out))   # console and the run's log file

    _main()


if __name__ == "__main__":
    main()
