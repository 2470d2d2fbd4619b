"""The seed paper's experiments: one command each, a Hydra multirun of biaxial members.

    python experiments/paper.py experiment=size_effect scale=reduced      # Example I
    python experiments/paper.py experiment=bedding_sweep scale=reduced    # Example II
    python experiments/paper.py experiment=size_effect scale=full launch.launcher=slurm \\
        hydra.launcher.partition=<partition>                              # on a cluster
    python experiments/paper.py experiment=size_effect scale=smoke dry_run=true   # the plan only

The command (the *driver*) writes the plan to ``<dir>/experiment.json``, prints
each member and the predicted time, and starts one multirun of this script with
one job per (factor, replicate) member (``member.index``): the joblib launcher
with ``launch.jobs`` jobs locally, submitit's local executor
(``launch.launcher=submitit_local``), or Slurm (``launch.launcher=slurm``,
conf/hydra/launcher/dembench_slurm.yaml). Every job runs with
``NUMBA_NUM_THREADS = launch.threads_per_job``. A job makes its specimen (and
its replicate's deposit, if no other job has: dembench.experiment), then runs
the biaxial test of experiments/biaxial.py in ``<dir>/<member>``: a finished
member is skipped, a started one resumed from its checkpoint, one killed before
its first checkpoint started anew. When the jobs are done the driver combines
the finished members into ``<dir>/combined.nc`` (dembench.io.combine), also
when some failed; run the same command again to finish those.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import os
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _config import (FABRICATION_DEFAULTS, PREDICTED_PARTICLE_STEPS_PER_SECOND,  # noqa: E402
                     BiaxialConfig, ConfigError, PaperConfig, ScaleConfig, Throughput,
                     duration_text,
                     predicted_seconds, register, register_paper)

log = logging.getLogger("paper")
ROOT = Path(__file__).resolve().parents[1]
LAUNCHERS = ("joblib", "submitit_local", "slurm")
SCALE_KEYS = {f.name for f in fields(ScaleConfig)}

#: with experiment.bedding_tolerance, the chance that a cut misses it (and another is made): 15
#: of the reduced sweep's first cuts in three runs (2026-12-22: 4 of 21, 2026-12-23: 5 of 18, 6 of
#: 21) missed 2 deg
PREDICTED_BEDDING_MISS = 15 / 60
#: the time of a pluviation and of a consolidation, as steps at the biaxial test's measured
#: cost per particle-step: the reduced runs of 2026-12-21 (tests at 0.6-0.7 M particle-steps
#: per CPU-second) took 0.31-0.34 CPU-s per particle for a deposit of 940 pentagons (~200,000
#: such steps, 0.85 of its lattice's fall_steps: the rain took 1.0-1.4 fall_steps at ~0.65 of
#: a test's cost per step) and 0.2 (size effect) to 0.47 (bedding sweep) for a consolidation;
#: bounded by the scale's max_steps
PREDICTED_DEPOSITION_STEPS_PER_FALL = 0.85
PREDICTED_CONSOLIDATION_STEPS = 200_000
#: a restrained consolidation's cost over a free one's, and (below) the spring stage's share of
#: one trial (a release-friction search runs the spring stage once, the release per trial).
#: Fitted to whole runs' time, not to step counts: with these (and a miss rate of 4/21) the plan
#: said 64 min for the reduced sweep of 2026-12-23 that took 59.5 (55.1 with the slope). Its
#: steps were 155 k a spring stage and 72 k a release (351 k a kept cut), about half those of
#: 2026-12-21 (368-809 k, when consolidation waited for the rattlers), but a consolidation step
#: costs more than the probe's test step and every trial measures e0: refitting the
#: fabrication's cost model from step counts is open (NOTES.md)
PREDICTED_RESTRAINED_FACTOR = 2.5
PREDICTED_SPRING_SHARE = 0.67
#: consolidations a specimen takes with experiment.target_void_ratio (the friction search):
#: 1-3, mean 2, for the reduced size effect's replicate 0 at 0.173 (2026-12-21)
PREDICTED_SEARCH_TRIALS = 2
#: CPU seconds of the run analysis (local.nc): per member and per particle and stored frame, on
#: the reduced runs' machine (1-3 s per member at 200-800 pentagons and 121 frames, once 12 s
#: with the compilation), at ANALYSIS_STEP_RATE; scaled with the measured step rate
ANALYSIS_SECONDS_PER_MEMBER = 1.0
ANALYSIS_SECONDS_PER_PARTICLE_FRAME = 1.5e-5
ANALYSIS_STEP_RATE = 0.6e6
#: experiment.void_ratio_searched: the Protocol's name of the friction each value searches
SEARCHED = {"release": "release_friction", "compaction": "friction"}
#: the specimen the machine's step cost is measured on before an experiment (member_throughput)
PROBE_SPECIMEN = ROOT / "data" / "specimen_1500_delta0.nc"
#: ratio of the network-aware time step of a consolidated specimen to the probe bound of
#: biaxial.validate (the main job on the shipped specimen: dt 1.466e-6 s against the probe's 2.788e-6 s)
NETWORK_STEP_FACTOR = 0.526


# --------------------------------------------------------------------------- the plan

def experiment_dir(dir_, kind, scale) -> Path:
    """The experiment's folder: ``dir`` if given, else outputs/experiments/<kind>_<scale>."""
    if dir_ not in (None, "None", "null", ""):
        return Path(dir_).resolve()
    return (ROOT / "outputs" / "experiments" / f"{kind}_{scale}").resolve()


def protocol_of(cfg: PaperConfig):
    """The experiment's dembench.experiment.Protocol at ``cfg.scale``; ConfigError if invalid."""
    from dembench.experiment import Protocol

    e = cfg.experiment
    if cfg.scale not in e.scales:
        raise ConfigError(f"invalid configuration:\n  scale = {cfg.scale!r}: allowed values "
                          f"{sorted(e.scales)} (experiment.scales)")
    s = e.scales[cfg.scale]
    if e.fabrication != e.kind:
        source = "no experiment's (the schema's class defaults)" if e.fabrication is None else \
            f"the {e.fabrication} experiment's"
        raise ConfigError(f"invalid configuration:\n  experiment.kind = {e.kind!r}, experiment."
                          f"fabrication = {e.fabrication!r}: the fabrication settings are {source}; "
                          f"choose experiment={e.kind} rather than setting experiment.kind, and a "
                          f"new experiment's yaml extends /experiment_schema/{e.kind}@_here_ (as "
                          f"conf/experiment/{e.kind}.yaml does)")
    from dembench.specimen import RATTLER_MODES, ROTATION_MODES, VOID_RATIO_DEFINITIONS

    for key, allowed in (("consolidation_rotation", ROTATION_MODES),
                         ("consolidation_rattlers", RATTLER_MODES),
                         ("void_ratio_searched", (*SEARCHED, None)),
                         ("void_ratio_definition", tuple(VOID_RATIO_DEFINITIONS))):
        if getattr(e, key) not in allowed:
            raise ConfigError(f"invalid configuration:\n  experiment.{key} = "
                              f"{getattr(e, key)!r}: allowed values {allowed}")
    if e.void_ratio_searched == "release" and e.consolidation_rotation != "restrained":
        raise ConfigError(f"invalid configuration:\n  experiment.void_ratio_searched = 'release': "
                          f"only a restrained consolidation has a release (experiment."
                          f"consolidation_rotation = {e.consolidation_rotation!r}); use "
                          f"'compaction' or null")
    pluviation = dict(spread=e.spread, mean_size=e.mean_size, size_range=tuple(e.size_range),
                      aspect_ratio=e.aspect_ratio, normal_stiffness=e.deposit_normal_stiffness,
                      density=cfg.material.density)
    pluviation.update(s.pluviation)                # a scale's own keys win
    try:
        return Protocol.paper(
            e.kind, tuple(s.factors), s.replicates, pluviation=pluviation,
            consolidation=dict(s.consolidation), n_particles=s.n_particles, delta=e.delta,
            seed=e.seed, height_to_width=e.height_to_width, sigma0=cfg.loading.sigma3,
            normal_stiffness=cfg.material.normal_stiffness,
            deposition_friction=e.deposition_friction,
            consolidation_rotation=e.consolidation_rotation,
            consolidation_friction=e.consolidation_friction,
            release_friction=e.release_friction, consolidation_rattlers=e.consolidation_rattlers,
            target_void_ratio=e.target_void_ratio if s.void_ratio_search else None,
            void_ratio_tolerance=e.void_ratio_tolerance, void_ratio_slope=e.void_ratio_slope,
            void_ratio_searched=SEARCHED.get(e.void_ratio_searched),
            void_ratio_definition=e.void_ratio_definition, align_bedding=bool(e.align_bedding),
            bedding_tolerance=e.bedding_tolerance,
            bedding_attempts=e.bedding_attempts if s.bedding_attempts is None
            else s.bedding_attempts)
    except ValueError as exc:
        # Protocol's messages start with the key: a scale's own, or the experiment's
        key = str(exc).split(" ", 1)[0].rstrip(":").split(".")[0]   # consolidation.rotation
        # (bedding_attempts is both: the scale's when it sets one)
        in_scale = key in SCALE_KEYS and (not hasattr(e, key) or getattr(s, key) is not None)
        where = f"experiment.scales.{cfg.scale}." if in_scale else "experiment."
        raise ConfigError(f"invalid configuration:\n  {where}{exc}") from None


def member_config(cfg: PaperConfig, member, specimen_file) -> BiaxialConfig:
    """The biaxial configuration of ``member`` (``specimen_file`` None: not made yet)."""
    s = cfg.experiment.scales[cfg.scale]
    b = BiaxialConfig(material=copy.deepcopy(cfg.material), loading=copy.deepcopy(cfg.loading),
                      output=copy.deepcopy(cfg.output), max_predicted_days=cfg.max_predicted_days,
                      name=f"{cfg.experiment.kind}/{member.name}")
    b.loading.final_axial_strain = s.final_axial_strain
    b.output.n_frames = s.n_frames
    b.output.progress = False
    if specimen_file is not None:
        b.specimen.path = str(specimen_file)
    else:
        # what the member's specimen will be, for the checks before anything is made
        e = cfg.experiment
        b.specimen.n_particles = member.n_particles
        b.specimen.delta = member.delta
        for key in ("height_to_width", "spread", "mean_size", "aspect_ratio",
                    "consolidation_friction"):
            setattr(b.specimen, key, getattr(e, key))
        b.specimen.size_range = list(e.size_range)
        b.specimen.seed = member.deposit_seed
    return b


def member_throughput(cfg: PaperConfig, member) -> Throughput:
    """The cost of a biaxial step on this machine now, measured with the member's settings.

    A throw-away test on the shipped specimen (:data:`PROBE_SPECIMEN`, 1500
    pentagons) under the member's material and loading, on the job's
    ``launch.threads_per_job`` numba threads: its specimens do not exist yet.
    Deposition and consolidation are predicted at the same cost per particle-step.
    """
    import numba

    import biaxial
    from dembench.specimen import Specimen

    bcfg = member_config(cfg, member, None)
    factory = biaxial.LoadingFactory()
    specimen = factory.specimen(bcfg, Specimen.load(PROBE_SPECIMEN))
    before = numba.get_num_threads()
    numba.set_num_threads(max(1, min(cfg.launch.threads_per_job, numba.config.NUMBA_NUM_THREADS)))
    try:
        return biaxial.measure_throughput(factory, bcfg, specimen, None, n_steps=10 ** 9)
    finally:
        numba.set_num_threads(before)


def member_prediction(cfg: PaperConfig, protocol, member, makes_deposit: bool,
                      throughput: Throughput | None = None) -> dict:
    """Predicted seconds of the member's specimen and test, from the cost model (_config).

    At ``throughput`` (:func:`member_throughput`) when given, else at the assumed constants.
    Wall seconds of ``deposit``, ``specimen``, ``test``, ``analysis`` and their ``total``, the
    total's CPU seconds (``cpu``) and the test's ``steps``.
    """
    import biaxial

    bcfg = member_config(cfg, member, None)
    dt = biaxial.validate(bcfg) * NETWORK_STEP_FACTOR     # checks ranges, step and time too
    shear_steps = math.ceil(bcfg.loading.final_axial_strain
                            / (bcfg.loading.strain_rate() * dt))
    n_dep, aspect = protocol.deposit_size()
    dep = 0
    if makes_deposit:
        from dembench.specimen import RAIN_DEFAULTS, fall_steps

        rain = {k: v for k, v in protocol.pluviation.items() if k in RAIN_DEFAULTS}
        fall = fall_steps(n_dep, height_to_width=aspect, seed=member.deposit_seed, **rain)
        dep = PREDICTED_DEPOSITION_STEPS_PER_FALL * fall
        dep = min(dep, int(protocol.pluviation.get("max_steps", max(4e5, 3 * fall))))
    con = min(PREDICTED_CONSOLIDATION_STEPS, int(protocol.consolidation.get("max_steps", 2e6)))
    trials = PREDICTED_SEARCH_TRIALS if protocol.target_void_ratio is not None else 1
    if protocol.consolidation.get("rotation") == "restrained":      # two servo stages
        con *= PREDICTED_RESTRAINED_FACTOR
        if protocol.target_void_ratio is not None and \
                protocol.searched_friction == "release_friction":   # one spring stage for all
            con *= (PREDICTED_SPRING_SHARE + trials * (1.0 - PREDICTED_SPRING_SHARE)) / trials
    t_dep = predicted_seconds(n_dep, dep, throughput) if makes_deposit else 0.0
    t_spec = trials * predicted_seconds(member.n_particles, con, throughput)
    if protocol.bedding_tolerance is not None:                      # cuts expected
        t_spec *= sum(PREDICTED_BEDDING_MISS ** k for k in range(protocol.bedding_attempts))
    t_test = predicted_seconds(member.n_particles, shear_steps, throughput,
                               bcfg.output.n_frames + 1)
    rate = PREDICTED_PARTICLE_STEPS_PER_SECOND if throughput is None else \
        throughput.n_particles / throughput.wall
    t_analysis = ((ANALYSIS_SECONDS_PER_MEMBER + ANALYSIS_SECONDS_PER_PARTICLE_FRAME
                   * member.n_particles * (bcfg.output.n_frames + 1)) * ANALYSIS_STEP_RATE
                  / rate) if bcfg.output.analysis else 0.0
    total = t_dep + t_spec + t_test + t_analysis
    # one-thread jobs on free cores take their CPU time; on a loaded machine the probe's
    # wall time per step is longer by its wait, which CPU time leaves out
    cpu = total if throughput is None else total * throughput.cpu / throughput.wall
    return dict(deposit=t_dep, specimen=t_spec, test=t_test, analysis=t_analysis,
                steps=shear_steps, total=total, cpu=cpu)


def schedule(times: list[float], jobs: int) -> float:
    """Wall time of running ``times`` in order on ``jobs`` workers (each takes the next)."""
    free = [0.0] * max(1, jobs)
    for t in times:
        k = min(range(len(free)), key=free.__getitem__)
        free[k] += t
    return max(free)


def member_state(run_dir: Path) -> str:
    """'done', 'started' (a checkpoint to resume from) or 'new'."""
    try:
        st = json.loads((run_dir / "status.json").read_text())
    except FileNotFoundError:
        return "new"
    except (OSError, ValueError):
        return "started"
    return "done" if st.get("done") else "started"


# --------------------------------------------------------------------------- one member

def run_member(cfg: PaperConfig, out: Path, hydra_record: dict | None = None) -> dict:
    """Make the member's specimen if needed and run (or resume, or skip) its test in ``out``."""
    import numba

    import biaxial
    from dembench.experiment import member_specimen

    numba.set_num_threads(min(cfg.launch.threads_per_job, numba.config.NUMBA_NUM_THREADS))
    protocol = protocol_of(cfg)
    members = protocol.members()
    k = cfg.member.index
    if not 0 <= k < len(members):
        raise ConfigError(f"invalid configuration:\n  member.index = {k}: allowed range "
                          f"[0, {len(members) - 1}]")
    member = members[k]
    folder = experiment_dir(cfg.dir, cfg.experiment.kind, cfg.scale)
    state = member_state(out)
    if state == "new":
        specimen = member_specimen(protocol, member, folder)
        bcfg = member_config(cfg, member, specimen)
        # no status.json: the run died before its first checkpoint, nothing to keep
        bcfg.overwrite = True
        log.info("%s: member %d (%s) starts", out, k, member.name)
    else:
        bcfg = member_config(cfg, member, None)
        bcfg.resume = str(out)
        log.info("%s: member %d (%s) is %s: resumed", out, k, member.name, state)
    summary = biaxial.run_experiment(bcfg, out, hydra_record=hydra_record)
    log.info(biaxial.summary_line(summary, out))
    return summary


# --------------------------------------------------------------------------- the driver

def plan_record(cfg: PaperConfig, protocol) -> dict:
    """What experiment.json holds: the protocol, the members and the dataset's attributes."""
    from dataclasses import asdict

    from omegaconf import OmegaConf

    s = cfg.experiment.scales[cfg.scale]
    p = asdict(protocol)
    p["factors"] = list(p["factors"])
    attrs = dict(scale=cfg.scale, preset="fast", normal_stiffness=cfg.material.normal_stiffness,
                 sigma3=cfg.loading.sigma3, axial_strain_rate=cfg.loading.strain_rate(),
                 safety_factor=cfg.loading.safety_factor,
                 density_scaling=cfg.loading.density_scaling,
                 restitution=cfg.material.restitution, friction=cfg.material.friction,
                 final_axial_strain=s.final_axial_strain, n_frames=s.n_frames,
                 consolidation_friction=protocol.consolidation_friction,
                 height_to_width=protocol.height_to_width,
                 protocol_sha256=protocol.digest())
    # only what the digest holds: e0's definition matters with a target, and the folders
    # made before it existed keep their plans
    if protocol.target_void_ratio is not None and protocol.void_ratio_definition != "outline":
        attrs["void_ratio_definition"] = protocol.void_ratio_definition
    return dict(protocol=p, attrs=attrs,
                members=[dict(index=i, name=m.name, factor=m.factor, replicate=m.replicate,
                              deposit_seed=m.deposit_seed, n_particles=m.n_particles,
                              delta=m.delta) for i, m in enumerate(protocol.members())],
                config=OmegaConf.to_yaml(OmegaConf.structured(cfg)))


def write_plan(folder: Path, record: dict):
    """experiment.json; an existing one must be of the same protocol (else ConfigError)."""
    from dembench.io import write_json_atomic

    path = folder / "experiment.json"
    if path.exists():
        old = json.loads(path.read_text())
        if old["attrs"]["protocol_sha256"] != record["attrs"]["protocol_sha256"] \
                or old["attrs"] != record["attrs"]:
            changed = sorted(k for k in set(old["attrs"]) | set(record["attrs"])
                             if old["attrs"].get(k) != record["attrs"].get(k))
            raise ConfigError(f"invalid configuration:\n  dir = {folder}: holds this experiment "
                              f"with other settings ({', '.join(changed)} differ; "
                              f"{path}); give another dir=, or delete the folder")
    folder.mkdir(parents=True, exist_ok=True)
    write_json_atomic(path, record)


def launcher_overrides(launch, n_members: int, folder: Path, hydra_overrides) -> list[str]:
    """The multirun's launcher overrides (the user's hydra.launcher.* ones are passed on)."""
    if launch.launcher not in LAUNCHERS:
        raise ConfigError(f"invalid configuration:\n  launch.launcher = {launch.launcher!r}: "
                          f"allowed values {LAUNCHERS}")
    if not 1 <= launch.jobs <= 4096:
        raise ConfigError(f"invalid configuration:\n  launch.jobs = {launch.jobs}: allowed "
                          f"range [1, 4096]")
    if launch.launcher == "joblib":
        out = ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={launch.jobs}"]
    elif launch.launcher == "submitit_local":
        out = ["hydra/launcher=submitit_local", f"hydra.launcher.tasks_per_node=1",
               f"hydra.launcher.cpus_per_task={launch.threads_per_job}",
               f"hydra.launcher.submitit_folder={folder}/.submitit/%j"]
    else:
        out = ["hydra/launcher=dembench_slurm",
               f"hydra.launcher.cpus_per_task={launch.threads_per_job}",
               f"hydra.launcher.array_parallelism={launch.jobs}",
               f"hydra.launcher.submitit_folder={folder}/.submitit/%j"]
    return out + [o for o in hydra_overrides if o.startswith("hydra.launcher.")]


def drive(cfg: PaperConfig, task_overrides, hydra_overrides) -> int:
    """Plan, predict, run the members' multirun and combine; returns the exit status."""
    from dembench.io.combine import combine_experiment

    protocol = protocol_of(cfg)
    folder = experiment_dir(cfg.dir, cfg.experiment.kind, cfg.scale)
    members = protocol.members()
    extra = launcher_overrides(cfg.launch, len(members), folder, hydra_overrides)
    states = [member_state(folder / m.name) for m in members]
    todo = [i for i, st in enumerate(states) if st != "done"]
    deposits_made = {r for r in range(protocol.replicates)
                     if any((folder / "deposits").glob(f"deposit_rep_{r}_seed_*.nc"))}
    rows, times, cpu, first = [], [], 0.0, set(deposits_made)
    throughput = member_throughput(cfg, members[0]) if todo else None
    for i, m in enumerate(members):
        makes = states[i] == "new" and m.replicate not in first
        if states[i] == "new":
            first.add(m.replicate)
        p = member_prediction(cfg, protocol, m, makes, throughput)
        t = 0.0 if states[i] == "done" else p["total"]
        times.append(t)
        cpu += 0.0 if states[i] == "done" else p["cpu"]
        rows.append(f"  {i:3d} {m.name:<22s} N = {m.n_particles:6d}  seed {m.deposit_seed:4d}  "
                    f"{states[i]:<8s} {p['steps']:8d} steps  predicted "
                    f"{duration_text(p['total'])}"
                    + (f" (deposit {duration_text(p['deposit'])})" if makes else ""))
    jobs = cfg.launch.jobs if cfg.launch.launcher != "slurm" else len(todo) or 1
    wall = schedule([times[i] for i in todo], jobs)
    print(f"paper: {cfg.experiment.kind} at scale {cfg.scale}: {len(members)} members "
          f"({len(todo)} to run) in {folder}", flush=True)
    print("\n".join(rows), flush=True)
    print(f"paper: predicted {duration_text(cpu)} of CPU, {duration_text(wall)} of wall "
          f"time with {jobs} job(s) at "
          f"{throughput.text() if throughput is not None else 'nothing left to run'}"
          f" (per job), the run analysis included", flush=True)
    if cfg.dry_run:
        return 0
    write_plan(folder, plan_record(cfg, protocol))
    status = 0
    if todo:
        # the jobs unpickle this script's configuration classes (module _config): submitit's
        # workers (and Slurm's, which inherit the environment) need experiments/ on the path
        path = os.pathsep.join(p for p in (str(Path(__file__).resolve().parent),
                                           os.environ.get("PYTHONPATH")) if p)
        env = dict(os.environ, NUMBA_NUM_THREADS=str(cfg.launch.threads_per_job),
                   HYDRA_FULL_ERROR="1", PYTHONPATH=path)
        cmd = [sys.executable, str(Path(__file__).resolve()), "-m", *task_overrides,
               f"member.index={','.join(str(i) for i in todo)}", *extra]
        print("paper:", " ".join(cmd), flush=True)
        status = subprocess.call(cmd, env=env)
    ds = combine_experiment(folder)
    done = int(ds["complete"].sum())
    print(f"paper: {done} of {len(members)} members complete; combined into "
          f"{folder / 'combined.nc'} (dembench.open_experiment)", flush=True)
    if done < len(members):
        print(f"paper: {len(members) - done} member(s) did not finish; run the same command "
              f"again to resume them", flush=True)
        status = status or 1
    return status


# --------------------------------------------------------------------------- Hydra entry point

def _member_name(kind, scale, index, *, _root_):
    if index in (None, "None", "null"):
        return "driver"
    from omegaconf import OmegaConf

    cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(PaperConfig),
                                              {"experiment": _root_.experiment,
                                               "scale": scale, "loading": _root_.loading,
                                               "material": _root_.material}))
    return protocol_of(cfg).members()[int(index)].name


def _register_resolvers():
    from omegaconf import OmegaConf

    if not OmegaConf.has_resolver("dembench_experiment_dir"):
        OmegaConf.register_new_resolver(
            "dembench_experiment_dir", lambda d, kind, scale: str(experiment_dir(d, kind, scale)))
    if not OmegaConf.has_resolver("dembench_member_name"):
        OmegaConf.register_new_resolver("dembench_member_name", _member_name)


def main():
    import hydra
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    register()
    register_paper()
    _register_resolvers()

    @hydra.main(version_base="1.3", config_path="../conf", config_name="paper")
    def _main(dcfg) -> None:
        hc = HydraConfig.get()
        cfg: PaperConfig = OmegaConf.to_object(dcfg)
        if cfg.member.index is None:
            if hc.mode is not None and str(hc.mode).endswith("MULTIRUN"):
                raise ConfigError("paper.py runs its own multirun: start it without -m")
            sys.exit(drive(cfg, list(hc.overrides.task), list(hc.overrides.hydra)))
        out = Path(hc.runtime.output_dir)
        record = {"config.yaml": OmegaConf.to_yaml(dcfg),
                  "overrides.yaml": OmegaConf.to_yaml(list(hc.overrides.task)),
                  "hydra.yaml": OmegaConf.to_yaml(OmegaConf.create({"hydra": hc}))}
        run_member(cfg, out, hydra_record=record)

    _main()


if __name__ == "__main__":
    main()
