"""Structured configuration of the biaxial experiment (Hydra 1.3; only experiments/ imports Hydra).

The dataclasses are the schema: a key that is not declared, or a value of the
wrong type, fails when Hydra composes the configuration, with the key's name.
:func:`check_ranges` then checks the physical ranges (and :func:`check_time_step`
the time step, which needs the particle shapes) before anything is simulated,
naming the parameter and its allowed range; every violation is listed at once.

Allowed ranges (a value outside can only be a mistake, or a run that never ends):

=================================  ==========================  ====================================
key                                range                       why the bound
=================================  ==========================  ====================================
specimen.n_particles               [10, 1e6]                   ~1 kB of memory per particle
specimen.height_to_width           [0.25, 10]                  a biaxial specimen, not a wall
specimen.delta                     [0, 180] deg                bedding angles are mod 180
specimen.spread                    [0, 90] deg
specimen.mean_size                 [1e-6, 1] m
specimen.size_range                0 < low <= high <= 10 low
specimen.aspect_ratio              [1, 5]
specimen.consolidation_friction    [0, 10]
specimen.seed                      [0, 2**63)                  numpy's generators
material.density                   [10, 1e5] kg/m^3            osmium is 2.3e4
material.normal_stiffness          [1e3, 1e13] Pa, and >= 1e3 sigma3 (the mean overlap at sigma3 is
                                   then ~0.7 % of a particle's area: 7e-4 at 1e4, docs/contact-law.md)
material.friction, platen_friction [0, 10]                     10 is sliding-free already
material.stiffness_ratio           (0, 1]
material.restitution               (0, 1]
loading.sigma3                     (0, 1e9] Pa                 grains crush far below 1 GPa
loading.axial_strain_rate          (0, ...] 1/s, I <= 0.1      null: the presets' I at sigma3
loading.final_axial_strain         (0, 0.5]
loading.time_step                  (0, critical step]
loading.safety_factor              (0, 1]
loading.density_scaling            [1, 1e6]
loading.local_damping              [0, 1)
loading.perturbation               [0, 0.1]                    rms initial velocity / platen speed
loading.perturbation_seed          [0, 2**63)
output.n_frames                    [1, 1e5], and at least 10 steps per frame
max_predicted_days                 > 0, or null for no bound   see below
=================================  ==========================  ====================================

Before it starts, a run states its predicted number of steps and time, and is
refused when the time exceeds ``max_predicted_days`` (default 7) unless that
bound is raised or set to null.

A specimen file and the configuration cannot disagree. With ``specimen.path``
set, the file fixes every other ``specimen.*`` key: leave them null (the
default) and the run fills them in from the file and records them in
config.yaml and the .nc attributes; a value that differs from the file's is
refused, naming both; a key the file does not record stays null (unknown) and
cannot be set. ``material.normal_stiffness`` must be the stiffness the
specimen was consolidated with (its contacts are in equilibrium at sigma0 with
it); ``material.density`` applies to the loaded specimen (gravity is off and
the consolidated state is static, so the packing does not depend on it; the
time step and the inertial number do). With ``specimen.path`` null, null keys
take :data:`FABRICATION_DEFAULTS`, the parameters of the shipped specimen.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

from hydra.experimental.callback import Callback

from dembench.checks import check_range
from dembench.presets import (DEPOSIT_NORMAL_STIFFNESS, FABRICATION, LOADING, MATERIAL,
                              PAPER_FABRICATION, SIZE_EFFECT)

MAX_INERTIAL_NUMBER = 0.1
#: particle-steps per second of one core assumed for the first estimate of a run's time,
#: made before its scene exists (the printed prediction is measured: ``Throughput``); from the
#: development machine (2-core Xeon @ 2.00 GHz): BiaxialTest on the shipped 1500-pentagon
#: specimen runs 0.29-0.34 M per CPU-second serial (BENCHMARKS.md, issue 9 run), the main job
#: ran 3.57e8 particle-steps in 1358 CPU-s (0.26 M, output and analysis included); the
#: 0.96 M of the earlier BENCHMARKS.md figure was a faster machine of the same kind
PREDICTED_PARTICLE_STEPS_PER_SECOND = 0.3e6
#: fixed cost of a step (membrane chain in Python, dispatch), s: 200 particles take ~0.3 ms
#: a step on that machine (1.1 ms of CPU under a load of 8, scaled by the main job's ratio)
PREDICTED_SECONDS_PER_STEP = 2.0e-4
#: fewest steps a stored frame may span (the last frame ends at the final strain exactly)
MIN_STEPS_PER_FRAME = 10

#: what null ``specimen.*`` keys are when fabricating: the parameters the shipped specimen
#: (data/specimen_1500_delta0.nc) was made with (``dembench.presets.FABRICATION``), so
#: ``specimen.path=null`` alone makes one by its protocol; but rained and consolidated at
#: material.normal_stiffness and rained at material.friction (the shipped one: 1e9 Pa, 0.5)
FABRICATION_DEFAULTS = {k: list(v) if isinstance(v, tuple) else v
                        for k, v in dataclasses.asdict(FABRICATION).items()}


class ConfigError(ValueError):
    """An out-of-range configuration value; the message names the parameter and its range."""


@dataclass
class SpecimenConfig:
    """How the specimen is made (dembench.specimen.fabricate) or where it is loaded from.

    null: from the specimen file when ``path`` is set, else FABRICATION_DEFAULTS.
    """

    n_particles: Optional[int] = None
    height_to_width: Optional[float] = None
    delta: Optional[float] = None                 # bedding-plane angle, degrees
    spread: Optional[float] = None                # std of the long-axis angles at deposition, deg
    mean_size: Optional[float] = None             # mean equivalent diameter, m
    size_range: Optional[List[float]] = None      # x mean_size
    aspect_ratio: Optional[float] = None          # particle elongation
    consolidation_friction: Optional[float] = None  # lowered friction while consolidating (sets e0)
    seed: Optional[int] = None
    path: Optional[str] = None          # a saved Specimen (.nc) instead of fabricating one


@dataclass
class MaterialConfig:
    """The particles and contacts; defaults: ``dembench.presets.MATERIAL`` (the fast preset)."""

    density: float = MATERIAL.density                   # kg/m^3
    normal_stiffness: float = MATERIAL.normal_stiffness  # k_n, Pa (k_n / sigma3 = 3e4)
    friction: float = MATERIAL.friction                 # tan 30 deg, interparticle friction
    platen_friction: float = MATERIAL.platen_friction   # tan 10 deg, particle-platen friction
    stiffness_ratio: float = MATERIAL.stiffness_ratio   # k_t / k_n
    restitution: float = MATERIAL.restitution           # sets the viscous contact damping


@dataclass
class LoadingConfig:
    """The biaxial loading; defaults: ``dembench.presets.LOADING`` (the fast preset)."""

    sigma3: float = LOADING.sigma3                      # confining stress (membrane), Pa
    # 1/s; null: the presets' inertial number (2e-3) at sigma3 and density_scaling, 1.25 at
    # 100 kPa and scaling 100 (dembench.presets.LOADING.strain_rate_at; strain_rate() below)
    axial_strain_rate: Optional[float] = None
    final_axial_strain: float = LOADING.final_axial_strain
    time_step: Optional[float] = None   # s; default safety_factor x critical step
    safety_factor: float = LOADING.safety_factor        # of the network and damping-aware step
    density_scaling: float = LOADING.density_scaling    # inertia x this factor; reported with I
    local_damping: float = LOADING.local_damping        # Cundall local damping, [0, 1)
    lateral: str = LOADING.lateral      # "membrane" (flexible) or "walls" (rigid, a baseline)
    perturbation: float = LOADING.perturbation  # rms initial velocity / platen speed: a replicate
    perturbation_seed: int = 0

    def strain_rate(self) -> float:
        """``axial_strain_rate``, or when null the presets' inertial number's rate at sigma3."""
        if self.axial_strain_rate is not None:
            return self.axial_strain_rate
        return LOADING.strain_rate_at(self.sigma3, self.density_scaling)


@dataclass
class OutputConfig:
    n_frames: int = 150                 # frames stored over the test (plus the initial one)
    record_every: int = 1               # every k-th frame goes into run.rrd
    checkpoint_every: int = 10          # frames between checkpoints
    trajectory: bool = True
    recording: bool = True
    figure: bool = True
    progress: Optional[bool] = None     # None: a bar only on a terminal
    rotation_range: float = 0.3         # rad, colour range of the rotations in run.rrd
    analysis: bool = True               # local.nc, bands and masks after the run and on resume


@dataclass
class BiaxialConfig:
    specimen: SpecimenConfig = field(default_factory=SpecimenConfig)
    material: MaterialConfig = field(default_factory=MaterialConfig)
    loading: LoadingConfig = field(default_factory=LoadingConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    resume: Optional[str] = None        # run directory of a killed run to continue
    overwrite: bool = False             # replace a started or finished run in the run directory
    max_predicted_days: Optional[float] = 7.0   # refuse longer predicted runs; null: no bound
    name: str = "biaxial"


def register():
    """Store the schema in Hydra's ConfigStore (as ``biaxial_schema``)."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name="biaxial_schema", node=BiaxialConfig)


def to_config(dcfg) -> BiaxialConfig:
    """The composed DictConfig as a BiaxialConfig, refusing keys the schema does not declare.

    Hydra's ``+key=value`` opens the node and OmegaConf.to_object then drops the
    extra key silently; here it is an error naming the key.
    """
    import dataclasses

    from omegaconf import DictConfig, OmegaConf

    unknown = []

    def walk(node, schema, prefix):
        names = {f.name: f for f in dataclasses.fields(schema)}
        for key in node.keys():
            if key not in names:
                unknown.append(prefix + str(key))
                continue
            sub = node._get_node(key)
            child = getattr(schema(), key) if dataclasses.is_dataclass(
                getattr(schema(), key, None)) else None
            if isinstance(sub, DictConfig) and child is not None:
                walk(sub, type(child), prefix + key + ".")

    walk(dcfg, BiaxialConfig, "")
    if unknown:
        raise ConfigError(f"invalid configuration: unknown key(s) {unknown}; the schema is "
                          f"experiments/_config.py")
    return OmegaConf.to_object(dcfg)


# --------------------------------------------------------------------------- validation

def _range(errors, name, value, *bounds, **kw):
    """``check_range``, its message appended to ``errors`` instead of raised."""
    try:
        check_range(name, value, *bounds, **kw)
    except ValueError as err:
        errors.append(str(err))


def check_ranges(cfg: BiaxialConfig):
    """Physical ranges that need no particle shapes; raises ConfigError listing every violation.

    The specimen keys are checked where they are known (see :func:`resolve_specimen`).
    """
    e = []
    s, m, ld, o = cfg.specimen, cfg.material, cfg.loading, cfg.output
    for name, low, high in (("n_particles", 10, 1e6), ("height_to_width", 0.25, 10.0),
                            ("delta", 0.0, 180.0), ("spread", 0.0, 90.0),
                            ("mean_size", 1e-6, 1.0), ("aspect_ratio", 1.0, 5.0),
                            ("consolidation_friction", 0.0, 10.0), ("seed", 0, 2.0 ** 63 - 1)):
        if getattr(s, name) is not None:
            _range(e, f"specimen.{name}", getattr(s, name), low, high)
    if s.size_range is not None and not (len(s.size_range) == 2 and 0.0 < s.size_range[0]
                                         <= s.size_range[1] <= 10.0 * s.size_range[0]):
        e.append(f"specimen.size_range = {list(s.size_range)!r}: need two factors "
                 f"0 < low <= high <= 10 low")
    _range(e, "material.density", m.density, 10.0, 1e5)
    _range(e, "material.normal_stiffness", m.normal_stiffness, 1e3, 1e13)
    _range(e, "material.friction", m.friction, 0.0, 10.0)
    _range(e, "material.platen_friction", m.platen_friction, 0.0, 10.0)
    _range(e, "material.stiffness_ratio", m.stiffness_ratio, 0.0, 1.0, low_open=True)
    _range(e, "material.restitution", m.restitution, 0.0, 1.0, low_open=True)
    _range(e, "loading.sigma3", ld.sigma3, 0.0, 1e9, low_open=True)
    if ld.axial_strain_rate is not None:       # null: the presets' I at sigma3
        _range(e, "loading.axial_strain_rate", ld.axial_strain_rate, 0.0, low_open=True)
    _range(e, "loading.final_axial_strain", ld.final_axial_strain, 0.0, 0.5, low_open=True)
    if ld.time_step is not None:
        _range(e, "loading.time_step", ld.time_step, 0.0, low_open=True)
    _range(e, "loading.safety_factor", ld.safety_factor, 0.0, 1.0, low_open=True)
    _range(e, "loading.density_scaling", ld.density_scaling, 1.0, 1e6)
    _range(e, "loading.local_damping", ld.local_damping, 0.0, 1.0, high_open=True)
    _range(e, "loading.perturbation", ld.perturbation, 0.0, 0.1)
    _range(e, "loading.perturbation_seed", ld.perturbation_seed, 0, 2**63 - 1)
    if ld.lateral not in ("membrane", "walls"):
        e.append(f"loading.lateral = {ld.lateral!r}: allowed values 'membrane', 'walls'")
    _range(e, "output.n_frames", o.n_frames, 1, 1e5)
    _range(e, "output.record_every", o.record_every, 1)
    _range(e, "output.checkpoint_every", o.checkpoint_every, 1)
    _range(e, "output.rotation_range", o.rotation_range, 0.0, low_open=True)
    if cfg.max_predicted_days is not None:
        _range(e, "max_predicted_days", cfg.max_predicted_days, 0.0, low_open=True)
    if not e:
        ratio = m.normal_stiffness / ld.sigma3
        if ratio < 1e3:
            e.append(f"material.normal_stiffness / loading.sigma3 = {m.normal_stiffness!r} / "
                     f"{ld.sigma3!r} = {ratio:.3g}: allowed range [1000, inf) (softer contacts "
                     f"overlap by more than ~0.7 % of a particle's area on average at sigma3)")
    if not e and s.mean_size is not None:
        i = inertial_number(cfg)
        if not i <= MAX_INERTIAL_NUMBER:
            top = MAX_INERTIAL_NUMBER / (s.mean_size * math.sqrt(
                m.density * ld.density_scaling / ld.sigma3))
            given = "null (the presets' I at sigma3: " \
                f"{ld.strain_rate():.4g} 1/s)" if ld.axial_strain_rate is None \
                else f"{ld.axial_strain_rate!r} 1/s"
            e.append(f"loading.axial_strain_rate = {given} gives the "
                     f"inertial number I = {i:.3g} (with specimen.mean_size, material.density "
                     f"x loading.density_scaling and loading.sigma3); allowed range "
                     f"(0, {top:.4g}] 1/s for I <= {MAX_INERTIAL_NUMBER}")
    if e:
        raise ConfigError("invalid configuration:\n  " + "\n  ".join(e))


def resolve_specimen(cfg: BiaxialConfig, file_values: dict | None, path=None):
    """Fill the null ``specimen.*`` keys in place; refuse keys that disagree with the file.

    ``file_values`` are the values the specimen file fixes (None for fabrication):
    ``{key: value or None (not recorded)}`` for every specimen key but ``path``,
    plus ``"normal_stiffness"`` (its consolidation stiffness, or None).
    """
    s = cfg.specimen
    if file_values is None:
        for key, default in FABRICATION_DEFAULTS.items():
            if getattr(s, key) is None:
                setattr(s, key, list(default) if isinstance(default, list) else default)
        return cfg
    e = []
    for key in FABRICATION_DEFAULTS:
        given, fixed = getattr(s, key), file_values.get(key)
        if given is None:
            setattr(s, key, fixed)
        elif fixed is None:
            e.append(f"specimen.{key} = {given!r}: the specimen file {path} does not record "
                     f"it, so it cannot be checked; leave it null")
        elif not _same(given, fixed):
            e.append(f"specimen.{key} = {given!r}, but the specimen file {path} has {fixed!r}: "
                     f"the file fixes it; leave specimen.{key} null (the file's value is "
                     f"recorded), or set specimen.path=null to fabricate a specimen with it")
    kn = file_values.get("normal_stiffness")
    if kn is not None and not _same(cfg.material.normal_stiffness, kn):
        e.append(f"material.normal_stiffness = {cfg.material.normal_stiffness!r}, but the "
                 f"specimen file {path} was consolidated with {kn!r}: its contacts are in "
                 f"equilibrium at sigma0 only with that stiffness; use it, or set "
                 f"specimen.path=null to fabricate a specimen with this one")
    if e:
        raise ConfigError("invalid configuration:\n  " + "\n  ".join(e))
    return cfg


def _same(a, b) -> bool:
    if isinstance(a, (list, tuple)) or isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=0.0)


@dataclass(frozen=True)
class Throughput:
    """What a scene's steps and frames cost, measured at start-up (:func:`biaxial.measure_throughput`).

    ``wall`` and ``cpu`` are seconds per step of ``n_particles`` particles,
    averaged over ``steps`` steps after a warm-up; ``frame_wall`` and
    ``frame_cpu`` the seconds of measuring one stored frame (its writing is not
    included: milliseconds).
    """

    n_particles: int
    steps: int
    wall: float
    cpu: float
    frame_wall: float = 0.0
    frame_cpu: float = 0.0

    def per_step(self, n_particles: int) -> tuple[float, float]:
        """(wall, CPU) seconds of one step of ``n_particles``: the fixed part of a step
        (:data:`PREDICTED_SECONDS_PER_STEP`) kept, the rest scaled with the number."""
        def scaled(t):
            fixed = min(PREDICTED_SECONDS_PER_STEP, 0.5 * t)
            return fixed + (t - fixed) * n_particles / self.n_particles
        return scaled(self.wall), scaled(self.cpu)

    def seconds(self, n_particles: int, n_steps: int, n_frames: int = 0) -> tuple[float, float]:
        """(wall, CPU) seconds of ``n_steps`` steps and ``n_frames`` frames of ``n_particles``."""
        wall, cpu = self.per_step(n_particles)
        scale = n_frames * n_particles / self.n_particles
        return n_steps * wall + scale * self.frame_wall, n_steps * cpu + scale * self.frame_cpu

    def text(self) -> str:
        return (f"{self.n_particles / self.wall / 1e6:.3g} M particle-steps/s "
                f"({self.n_particles / self.cpu / 1e6:.3g} M per CPU-second) and "
                f"{self.frame_wall:.2g} s a frame, measured over {self.steps} steps at start-up")


def predicted_seconds(n_particles: int, n_steps: int, throughput: Throughput | None = None,
                      n_frames: int = 0) -> float:
    """Predicted wall time (s) of ``n_steps`` steps (and ``n_frames`` frames) of ``n_particles``.

    From a ``throughput`` measured on this machine when given; otherwise the
    first estimate of the constants, for checks made before the scene exists.
    """
    if throughput is not None:
        return throughput.seconds(n_particles, n_steps, n_frames)[0]
    return n_steps * (PREDICTED_SECONDS_PER_STEP
                      + n_particles / PREDICTED_PARTICLE_STEPS_PER_SECOND)


def check_predicted_time(cfg: BiaxialConfig, n_particles: int, n_steps: int,
                         throughput: Throughput | None = None, n_frames: int = 0) -> str:
    """The prediction as a sentence; ConfigError if it exceeds ``max_predicted_days``."""
    t = predicted_seconds(n_particles, n_steps, throughput, n_frames)
    rate = throughput.text() if throughput is not None else \
        f"{PREDICTED_PARTICLE_STEPS_PER_SECOND / 1e6:g} M particle-steps/s (assumed)"
    text = f"{n_steps} steps of {n_particles} particles, predicted {duration_text(t)} at {rate}"
    if cfg.max_predicted_days is not None and t > 86400.0 * cfg.max_predicted_days:
        raise ConfigError(f"invalid configuration:\n  the run would take {text}, beyond "
                          f"max_predicted_days = {cfg.max_predicted_days!r}; check "
                          f"material.normal_stiffness, loading.axial_strain_rate, "
                          f"loading.time_step and specimen.n_particles, or raise "
                          f"max_predicted_days (null: no bound)")
    return text


def duration_text(t: float) -> str:
    """A duration in s, min, h or days, for log lines."""
    if t < 120:
        return f"{t:.0f} s"
    if t < 7200:
        return f"{t / 60:.0f} min"
    if t < 3 * 86400:
        return f"{t / 3600:.1f} h"
    return f"{t / 86400:.3g} days"


def inertial_number(cfg: BiaxialConfig) -> float:
    """I = rate d sqrt(rho_scaled / sigma3), with the mean particle size d."""
    s, m, ld = cfg.specimen, cfg.material, cfg.loading
    return ld.strain_rate() * s.mean_size * math.sqrt(m.density * ld.density_scaling
                                                      / ld.sigma3)


def check_time_step(cfg: BiaxialConfig, critical_dt: float) -> float:
    """The time step to use: ``loading.time_step`` (checked) or safety_factor x critical."""
    dt = cfg.loading.time_step
    if dt is None:
        return cfg.loading.safety_factor * critical_dt
    if not 0.0 < float(dt) <= critical_dt:
        raise ConfigError(f"invalid configuration:\n  loading.time_step = {dt!r} s: allowed "
                          f"range (0, {critical_dt:.6g}] (the critical time step of these "
                          f"particles, stiffness and density scaling)")
    return float(dt)


# --------------------------------------------------------------------------- sweeps

class ValidateSweep(Callback):
    """Hydra callback: check every member of a command-line sweep before the first one runs.

    The basic sweeper runs the members one after the other, so a bad value would
    surface only when its turn comes, after hours of the others. This callback
    composes each member's configuration (``on_multirun_start``) and runs the
    experiment's checks (ranges, specimen file, time step, predicted time) on it;
    one failing member stops the sweep (exit status 1) before anything runs,
    listing all of them.
    Sweeps defined in ``hydra.sweeper.params`` are not expanded here.
    """

    def __init__(self, validate=None):
        self._validate = validate

    def on_multirun_start(self, config, **kwargs):
        from hydra import compose
        from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
        from hydra.core.override_parser.overrides_parser import OverridesParser

        validate = self._validate
        if validate is None:
            from biaxial import validate
        parsed = OverridesParser.create().parse_overrides(list(config.hydra.overrides.task))
        swept = {o.get_key_element() for o in parsed if o.is_sweep_override()}
        members = [job for batch in BasicSweeper.split_arguments(parsed, None) for job in batch]
        bad = []
        for k, job in enumerate(members):
            try:
                validate(to_config(compose(config.hydra.job.config_name, overrides=list(job))))
            except ConfigError as exc:
                label = " ".join(o for o in job if o.split("=", 1)[0] in swept)
                bad.append(f"member {k} ({label}): {exc}")
        if bad:
            # Hydra turns a callback's exceptions into warnings and goes on: exit instead
            raise SystemExit(f"{len(bad)} of the {len(members)} sweep members are invalid; "
                             f"none was run:\n" + "\n".join(bad))


# --------------------------------------------------------------------------- the paper's experiments

@dataclass
class ScaleConfig:
    """One scale of an experiment (conf/experiment/<name>.yaml, ``scales.<scale>``)."""

    factors: List[float] = field(default_factory=list)   # sizes (size effect) or deltas (deg)
    replicates: int = 3                 # independent deposits
    n_particles: Optional[int] = None   # bedding sweep: every specimen's size
    final_axial_strain: float = 0.24
    n_frames: int = 120
    pluviation: Dict[str, Any] = field(default_factory=dict)     # dembench.specimen.pluviate
    consolidation: Dict[str, Any] = field(default_factory=dict)  # dembench.specimen.consolidate
    void_ratio_search: bool = True      # false: one consolidation even with a target_void_ratio
    bedding_attempts: Optional[int] = None  # cuts at most per specimen here; null: the experiment's


@dataclass
class ExperimentConfig:
    """Examples I and II of the seed paper (dembench.experiment.Protocol.paper).

    The fabrication settings' defaults are each experiment's own (dembench.presets.SIZE_EFFECT
    and BEDDING_SWEEP): conf/experiment/<kind>.yaml extends the schema node
    ``experiment_schema/<kind>`` that :func:`register_paper` stores with them, and which names
    itself in ``fabrication``. A yaml that extends no node (or another kind's) is refused by
    ``paper.protocol_of`` rather than run with the size effect's settings (the defaults here).
    """

    kind: str = "size_effect"           # size_effect | bedding_sweep
    # the experiment_schema node the settings come from: a label the node sets, which
    # paper.protocol_of checks against kind (it does not compare the values themselves)
    fabrication: Optional[str] = None
    scales: Dict[str, ScaleConfig] = field(default_factory=dict)
    delta: float = 0.0                  # size effect: the bedding angle, deg
    seed: int = SIZE_EFFECT.seed        # replicate r's deposit is pluviated with seed + r
    height_to_width: float = FABRICATION.height_to_width
    # free: the e0 search's first trial; restrained: the spring stage's
    consolidation_friction: float = SIZE_EFFECT.consolidation_friction
    consolidation_rotation: str = SIZE_EFFECT.consolidation_rotation   # free | restrained
    release_friction: float = SIZE_EFFECT.release_friction  # restrained: the e0 search's first
    consolidation_rattlers: str = "excluded"  # included: consolidation waits for them (before 2026-12-23)
    deposition_friction: float = SIZE_EFFECT.deposition_friction  # while pluviating
    align_bedding: bool = SIZE_EFFECT.align_bedding  # turn so the cut's fabric points at delta
    # sweep: cut again beyond this many degrees off delta; null: keep the first cut
    bedding_tolerance: Optional[float] = SIZE_EFFECT.bedding_tolerance
    bedding_attempts: int = SIZE_EFFECT.bedding_attempts  # cuts at most per specimen then
    # e0 every specimen is consolidated to; null: one consolidation, whatever e0 it gives
    target_void_ratio: Optional[float] = SIZE_EFFECT.target_void_ratio
    void_ratio_tolerance: float = SIZE_EFFECT.void_ratio_tolerance
    # d e0 / d friction placing the search's second trial; null: friction 0 for it
    void_ratio_slope: Optional[float] = SIZE_EFFECT.void_ratio_slope
    # the friction e0 is searched on: release (restrained) | compaction (the spring stage's for a
    # restrained consolidation, repeated per trial); null: release if restrained, else compaction
    void_ratio_searched: Optional[str] = None
    # the definition target_void_ratio is on: outline (global.nc's void_ratio) | interior
    # (void_ratio_interior: without the surface voids, whose share depends on the size)
    void_ratio_definition: str = SIZE_EFFECT.void_ratio_definition
    spread: float = FABRICATION.spread  # deposition: long-axis spread, deg
    mean_size: float = FABRICATION.mean_size  # m
    size_range: List[float] = field(default_factory=lambda: list(FABRICATION.size_range))
    aspect_ratio: float = FABRICATION.aspect_ratio
    deposit_normal_stiffness: float = DEPOSIT_NORMAL_STIFFNESS   # Pa


@dataclass
class LaunchConfig:
    """How the members run: locally (joblib, submitit's local executor) or on Slurm."""

    launcher: str = "joblib"            # joblib | submitit_local | slurm
    jobs: int = 2                       # members at a time (joblib; submitit's array_parallelism)
    threads_per_job: int = 1            # NUMBA_NUM_THREADS of each member


@dataclass
class MemberConfig:
    index: Optional[int] = None         # set by the experiment's multirun: one member per job


@dataclass
class PaperConfig:
    experiment: ExperimentConfig = field(default_factory=ExperimentConfig)
    scale: str = "reduced"              # a key of experiment.scales: full | reduced | smoke
    dir: Optional[str] = None           # the experiment's folder; null: outputs/experiments/<kind>_<scale>
    launch: LaunchConfig = field(default_factory=LaunchConfig)
    member: MemberConfig = field(default_factory=MemberConfig)
    dry_run: bool = False               # print the plan and the predicted time, run nothing
    specimen: SpecimenConfig = field(default_factory=SpecimenConfig)
    material: MaterialConfig = field(default_factory=MaterialConfig)
    loading: LoadingConfig = field(default_factory=LoadingConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    max_predicted_days: Optional[float] = 7.0
    name: str = "paper"


def register_paper():
    """Store the experiments' schema in Hydra's ConfigStore: ``paper_schema``, and in the group
    ``experiment_schema`` one node per experiment with its fabrication settings (``<kind>``,
    from dembench.presets.PAPER_FABRICATION), which conf/experiment/<kind>.yaml extends."""
    from hydra.core.config_store import ConfigStore

    store = ConfigStore.instance()
    store.store(name="paper_schema", node=PaperConfig)
    for kind, fabrication in PAPER_FABRICATION.items():
        store.store(group="experiment_schema", name=kind,
                    node=ExperimentConfig(kind=kind, fabrication=kind,
                                          **dataclasses.asdict(fabrication)))
