"""Structured configuration of the biaxial experiment (Hydra 1.3; only experiments/ imports Hydra).

The dataclasses are the schema: a key that is not declared, or a value of the
wrong type, fails when Hydra composes the configuration, with the key's name.
:func:`validate` then checks the physical ranges (and the time step and the
inertial number, which need the particle shapes) before anything is simulated,
naming the parameter and its allowed range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, Optional

MAX_INERTIAL_NUMBER = 0.1


class ConfigError(ValueError):
    """An out-of-range configuration value; the message names the parameter and its range."""


@dataclass
class SpecimenConfig:
    """How the specimen is made (dembench.specimen.fabricate) or where it is loaded from."""

    n_particles: int = 400
    height_to_width: float = 2.2
    delta: float = 0.0                  # bedding-plane angle, degrees
    spread: float = 10.0                # std of the long-axis angles at deposition, degrees
    mean_size: float = 1e-3             # mean equivalent diameter, m
    size_range: List[float] = field(default_factory=lambda: [0.6, 1.4])  # x mean_size
    aspect_ratio: float = 1.4           # particle elongation
    consolidation_friction: float = 0.1  # lowered friction during consolidation (sets e0)
    seed: int = 0
    path: Optional[str] = None          # a saved Specimen (.nc) instead of fabricating one


@dataclass
class MaterialConfig:
    density: float = 2650.0             # kg/m^3
    normal_stiffness: float = 1e9       # k_n, Pa
    friction: float = 0.577             # tan 30 deg, interparticle friction coefficient
    platen_friction: float = 0.176      # tan 10 deg, particle-platen friction coefficient
    stiffness_ratio: float = 0.5        # k_t / k_n
    restitution: float = 0.2            # sets the viscous contact damping


@dataclass
class LoadingConfig:
    sigma3: float = 100e3               # confining stress (membrane pressure), Pa
    axial_strain_rate: float = 0.5      # 1/s, compression (I = 8e-4 with density_scaling 100)
    final_axial_strain: float = 0.15
    time_step: Optional[float] = None   # s; default safety_factor x critical step
    safety_factor: float = 0.35        # of the network and damping-aware critical step
    density_scaling: float = 100.0      # inertia x this factor (quasi-static); reported with I
    local_damping: float = 0.0          # Cundall local damping coefficient, [0, 1)
    lateral: str = "membrane"           # "membrane" (flexible) or "walls" (rigid, a baseline)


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

def _range(errors, name, value, low=None, high=None, low_open=False, high_open=False):
    try:
        v = float(value)
    except (TypeError, ValueError):
        errors.append(f"{name} = {value!r}: must be a number")
        return
    ok = math.isfinite(v)
    if low is not None:
        ok &= v > low if low_open else v >= low
    if high is not None:
        ok &= v < high if high_open else v <= high
    if not ok:
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        lb = "(" if low is None or low_open else "["
        hb = ")" if high is None or high_open else "]"
        errors.append(f"{name} = {value!r}: allowed range {lb}{lo}, {hi}{hb}")


def check_ranges(cfg: BiaxialConfig):
    """Physical ranges that need no particle shapes; raises ConfigError listing every violation."""
    e = []
    s, m, ld, o = cfg.specimen, cfg.material, cfg.loading, cfg.output
    _range(e, "specimen.n_particles", s.n_particles, 10)
    _range(e, "specimen.height_to_width", s.height_to_width, 0.0, low_open=True)
    _range(e, "specimen.delta", s.delta, 0.0, 180.0)
    _range(e, "specimen.spread", s.spread, 0.0, 90.0)
    _range(e, "specimen.mean_size", s.mean_size, 0.0, low_open=True)
    if len(s.size_range) != 2 or not 0.0 < s.size_range[0] <= s.size_range[1]:
        e.append(f"specimen.size_range = {list(s.size_range)!r}: need two factors "
                 f"0 < low <= high")
    _range(e, "specimen.aspect_ratio", s.aspect_ratio, 1.0)
    _range(e, "specimen.consolidation_friction", s.consolidation_friction, 0.0)
    _range(e, "material.density", m.density, 0.0, low_open=True)
    _range(e, "material.normal_stiffness", m.normal_stiffness, 0.0, low_open=True)
    _range(e, "material.friction", m.friction, 0.0)
    _range(e, "material.platen_friction", m.platen_friction, 0.0)
    _range(e, "material.stiffness_ratio", m.stiffness_ratio, 0.0, 1.0, low_open=True)
    _range(e, "material.restitution", m.restitution, 0.0, 1.0, low_open=True)
    _range(e, "loading.sigma3", ld.sigma3, 0.0, low_open=True)
    _range(e, "loading.axial_strain_rate", ld.axial_strain_rate, 0.0, low_open=True)
    _range(e, "loading.final_axial_strain", ld.final_axial_strain, 0.0, 0.5, low_open=True)
    if ld.time_step is not None:
        _range(e, "loading.time_step", ld.time_step, 0.0, low_open=True)
    _range(e, "loading.safety_factor", ld.safety_factor, 0.0, 1.0, low_open=True)
    _range(e, "loading.density_scaling", ld.density_scaling, 1.0)
    _range(e, "loading.local_damping", ld.local_damping, 0.0, 1.0, high_open=True)
    if ld.lateral not in ("membrane", "walls"):
        e.append(f"loading.lateral = {ld.lateral!r}: allowed values 'membrane', 'walls'")
    _range(e, "output.n_frames", o.n_frames, 1)
    _range(e, "output.record_every", o.record_every, 1)
    _range(e, "output.checkpoint_every", o.checkpoint_every, 1)
    _range(e, "output.rotation_range", o.rotation_range, 0.0, low_open=True)
    if not e:
        i = inertial_number(cfg)
        if not i <= MAX_INERTIAL_NUMBER:
            top = MAX_INERTIAL_NUMBER / (s.mean_size * math.sqrt(
                m.density * ld.density_scaling / ld.sigma3))
            e.append(f"loading.axial_strain_rate = {ld.axial_strain_rate!r} 1/s gives the "
                     f"inertial number I = {i:.3g} (with mean_size, density x density_scaling "
                     f"and sigma3); allowed range (0, {top:.4g}] 1/s for I <= "
                     f"{MAX_INERTIAL_NUMBER}")
    if e:
        raise ConfigError("invalid configuration:\n  " + "\n  ".join(e))


def inertial_number(cfg: BiaxialConfig) -> float:
    """I = rate d sqrt(rho_scaled / sigma3), with the mean particle size d."""
    s, m, ld = cfg.specimen, cfg.material, cfg.loading
    return ld.axial_strain_rate * s.mean_size * math.sqrt(m.density * ld.density_scaling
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
