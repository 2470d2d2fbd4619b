"""Configuration of experiments/biaxial.py: composition errors name the key, ranges the parameter."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

import biaxial
from _config import BiaxialConfig, ConfigError, register, to_config
from small_runs import small_cfg

ROOT = Path(__file__).resolve().parents[2]
CONF = str(ROOT / "conf")
register()
biaxial._register_resolvers()


class NoSimulation(biaxial.LoadingFactory):
    """Fails the test if anything is fabricated or built."""

    def specimen(self, cfg, loaded, progress=None):
        raise AssertionError("simulated before validating")

    def build(self, cfg, specimen, dt):
        raise AssertionError("simulated before validating")


def _compose(overrides=()):
    with initialize_config_dir(version_base="1.3", config_dir=CONF):
        return compose("biaxial", overrides=list(overrides))


def _chain(exc):
    msgs = []
    while exc is not None:
        msgs.append(str(exc))
        exc = exc.__cause__ or exc.__context__
    return "\n".join(msgs)


def test_defaults_and_groups_compose_to_the_schema():
    cfg = OmegaConf.to_object(_compose(["specimen=paper_c", "loading.sigma3=50e3"]))
    assert isinstance(cfg, BiaxialConfig)
    assert cfg.specimen.n_particles == 4500 and cfg.specimen.height_to_width == 2.2
    assert cfg.loading.sigma3 == 50e3
    assert _compose(["specimen=paper_a"]).specimen.n_particles == 18000
    assert _compose(["specimen.n_particles=4500"]).specimen.n_particles == 4500


def test_the_schema_takes_its_defaults_from_the_library():
    """The main job's material and loading are dembench.presets' (stated once, there)."""
    import dataclasses

    from dembench.presets import LOADING, MATERIAL

    main = OmegaConf.to_object(_compose())
    for preset, group in ((MATERIAL, main.material), (LOADING, main.loading)):
        for f in dataclasses.fields(preset):
            if hasattr(group, f.name) and f.name != "axial_strain_rate":
                assert getattr(group, f.name) == getattr(preset, f.name), f.name
    # the rate is the presets' inertial number's at the config's sigma3 (null in the config)
    assert main.loading.axial_strain_rate is None
    assert main.loading.strain_rate() == LOADING.axial_strain_rate == 1.25


def test_the_default_strain_rate_keeps_the_presets_inertial_number_at_any_sigma3(specimen_200):
    """Library and config alike: rate ~ sqrt(sigma3 / scaling), so I stays 2e-3."""
    from dembench.loading import BiaxialTest
    from dembench.presets import LOADING

    assert LOADING.strain_rate_at(1e5, 100.0) == 1.25                 # exactly the preset's
    assert LOADING.strain_rate_at(1e4, 100.0) == pytest.approx(1.25 * 0.1 ** 0.5, rel=1e-15)
    assert LOADING.strain_rate_at(1e5, 25.0) == pytest.approx(2.5, rel=1e-15)
    preset = BiaxialTest(specimen_200)
    for sigma3, scaling in ((1e4, 100.0), (1e6, 100.0), (1e5, 1.0)):
        test = BiaxialTest(specimen_200, sigma3=sigma3, density_scaling=scaling)
        assert test.inertial_number == pytest.approx(preset.inertial_number, rel=1e-12)
        cfg = OmegaConf.to_object(_compose([f"loading.sigma3={sigma3}",
                                            f"loading.density_scaling={scaling}"]))
        assert cfg.loading.strain_rate() == test.strain_rate
    # an explicit rate is kept, in both
    assert BiaxialTest(specimen_200, sigma3=1e4, strain_rate=1.25).strain_rate == 1.25
    assert OmegaConf.to_object(_compose(["loading.sigma3=1e4", "loading.axial_strain_rate=1.25"])
                               ).loading.strain_rate() == 1.25


def test_the_library_defaults_build_the_main_jobs_test():
    """``BiaxialTest(specimen)`` in a notebook is the test the main job builds on that specimen."""
    from dembench.loading import BiaxialTest

    cfg = to_config(_compose())
    factory = biaxial.LoadingFactory()
    specimen = factory.load(cfg)
    main = factory.build(cfg, factory.specimen(cfg, specimen), None)
    notebook = BiaxialTest(specimen)
    for name in ("strain_rate", "inertial_number", "sigma3", "platen_speed", "ramp_steps",
                 "lateral"):
        assert getattr(notebook, name) == getattr(main, name), name
    assert (notebook.sim.dt, notebook.sim.kn, notebook.sim.density_scaling) == \
        (main.sim.dt, main.sim.kn, main.sim.density_scaling)
    assert [repr(e) for e in notebook.sim.scene.effects] == \
        [repr(e) for e in main.sim.scene.effects]
    assert [repr(w) for w in notebook.sim.scene.walls] == [repr(w) for w in main.sim.scene.walls]


@pytest.mark.parametrize("override, key", [
    ("specimen.n_partcles=4500", "specimen.n_partcles"),
    ("+loading.sigma_3=1e5", "sigma_3"),
    ("loading.sigma3=abc", "loading.sigma3"),
    ("output.n_frames=1.5", "output.n_frames"),
    ("material.friction=[1]", "material.friction"),
])
def test_wrong_key_or_type_fails_at_composition_naming_it(override, key):
    with pytest.raises((ConfigCompositionException, ConfigError)) as info:
        to_config(_compose([override]))
    assert key in _chain(info.value)


@pytest.mark.parametrize("path, value, name", [
    ("material.normal_stiffness", -1e9, "material.normal_stiffness"),
    ("material.density", -5.0, "material.density"),
    ("material.friction", -0.1, "material.friction"),
    ("specimen.n_particles", 9, "specimen.n_particles"),
    ("loading.sigma3", 0.0, "loading.sigma3"),
    ("loading.final_axial_strain", 0.9, "loading.final_axial_strain"),
    ("loading.axial_strain_rate", 1e4, "loading.axial_strain_rate"),   # inertial number > 0.1
    ("loading.time_step", 1.0, "loading.time_step"),                   # above the critical step
])
def test_out_of_range_values_fail_before_simulating(tmp_path, path, value, name):
    cfg = BiaxialConfig()           # fabrication: every specimen key is checked
    group, key = path.split(".")
    setattr(getattr(cfg, group), key, value)
    with pytest.raises(ConfigError) as info:
        biaxial.run_experiment(cfg, tmp_path / "run", factory=NoSimulation())
    msg = str(info.value)
    assert name in msg and "allowed range" in msg
    if key == "axial_strain_rate":
        assert "inertial number" in msg
    assert [p.name for p in (tmp_path / "run").iterdir()] == [".lock"]


def test_all_violations_are_listed_at_once():
    cfg = small_cfg()
    cfg.material.density = -1.0
    cfg.material.friction = -1.0
    with pytest.raises(ConfigError) as info:
        biaxial.validate(cfg)
    assert "material.density" in str(info.value) and "material.friction" in str(info.value)


def test_command_line_reports_the_key_and_the_range(tmp_path):
    env = dict(os.environ, HYDRA_FULL_ERROR="0")
    script = str(ROOT / "experiments" / "biaxial.py")
    bad_key = subprocess.run([sys.executable, script, "specimen.n_partcles=4500",
                              f"hydra.run.dir={tmp_path}/a"], capture_output=True, text=True,
                             env=env, timeout=120)
    assert bad_key.returncode != 0 and "n_partcles" in bad_key.stderr + bad_key.stdout
    bad_value = subprocess.run([sys.executable, script, "material.normal_stiffness=-1",
                                f"hydra.run.dir={tmp_path}/b"], capture_output=True, text=True,
                               env=env, timeout=120)
    out = bad_value.stderr + bad_value.stdout
    assert bad_value.returncode != 0
    assert "material.normal_stiffness = -1.0: allowed range [1000, 1e+13]" in out


def test_resume_runs_in_the_given_run_directory(tmp_path):
    if not OmegaConf.has_resolver("dembench_run_dir"):
        OmegaConf.register_new_resolver("dembench_run_dir", biaxial._run_dir)
    with initialize_config_dir(version_base="1.3", config_dir=CONF):
        cfg = compose("biaxial", overrides=[f"resume={tmp_path}"], return_hydra_config=True)
        assert cfg.hydra.run.dir == str(tmp_path)
        fresh = compose("biaxial", return_hydra_config=True)
        assert fresh.hydra.run.dir.startswith("outputs/biaxial/")
