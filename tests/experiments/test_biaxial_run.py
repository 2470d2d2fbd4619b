"""experiments/biaxial.py end to end on the real BiaxialTest: outputs, kill and resume, records."""

import json

import numpy as np
import pytest

import biaxial
from _config import BiaxialConfig
from small_runs import assert_same_checkpoint, assert_same_run, small_cfg
from dembench.io import open_series, open_trajectory
from dembench.viz.recording import read_recording


def _cfg():
    return small_cfg(final_axial_strain=0.003, n_frames=6, checkpoint_every=2,
                     output__record_every=2, output__recording=True, output__figure=True)


@pytest.fixture(scope="module")
def unbroken(tmp_path_factory):
    out = tmp_path_factory.mktemp("unbroken")
    summary = biaxial.run_experiment(_cfg(), out)
    return out, summary


def test_run_directory_holds_every_output(unbroken, specimen_200):
    out, summary = unbroken
    for name in ("config.yaml", "trajectory.nc", "global.nc", "checkpoint.npz", "run.rrd",
                 "biaxial.png", "status.json", "reference.json", "specimen.nc", "biaxial.log"):
        assert (out / name).exists(), name
    stored = biaxial.load_config(out / "config.yaml")
    # what config.yaml says is what was simulated: the file's values filled in
    assert stored.specimen.n_particles == specimen_200.n == 200
    assert stored.specimen.consolidation_friction == 0.03 and stored.specimen.delta == 0.0
    assert stored.specimen.height_to_width == 2.2
    assert stored.loading == _cfg().loading and stored.material == _cfg().material
    status = json.loads((out / "status.json").read_text())
    with open_series(out / "global.nc") as gs, open_trajectory(out / "trajectory.nc") as ds:
        assert gs.sizes["frame"] == ds.sizes["frame"] == 7
        text = (out / "config.yaml").read_text()
        assert ds.attrs["config"] == gs.attrs["config"] == text
        assert gs.attrs["config_sha256"] == status["config_sha256"] == biaxial.config_digest(text)
        assert gs.attrs["run_id"] == status["run_id"]
        assert gs["stress_ratio"].attrs["units"] == "1"
        steps = gs["step"].values
        assert np.all(np.diff(steps[:-1]) == status["frame_every"])
    assert summary["n_frames"] == 7 and summary["peak_stress_ratio"] > 1.0
    line = biaxial.summary_line(summary, out)
    for word in ("peak stress ratio", "steady", "final eps_v", "wall", "particle-steps/s"):
        assert word in line
    assert status["done"] is True
    assert read_recording(out / "run.rrd")["/specimen/particles"]["rows"] == 4  # frames 0, 2, 4, 6


def test_the_run_ends_at_the_final_strain_within_one_step(unbroken):
    out, summary = unbroken
    status = json.loads((out / "status.json").read_text())
    increment = _cfg().loading.axial_strain_rate * status["dt"]
    target = _cfg().loading.final_axial_strain
    assert 0.0 <= summary["final_axial_strain"] - target < increment


def test_killed_run_resumes_to_the_unbroken_result(unbroken, tmp_path):
    ref_dir, ref_summary = unbroken
    out = tmp_path / "run"
    with pytest.raises(biaxial._Kill):
        # frames 1..3 written, checkpoint at 2: frame 3 lies beyond it
        biaxial.run_experiment(_cfg(), out, kill_after_frames=3)
    with open_series(out / "global.nc") as gs:
        assert gs.sizes["frame"] == 4
    assert json.loads((out / "status.json").read_text())["checkpoint_frame"] == 2
    cfg = BiaxialConfig(resume=str(out))
    summary = biaxial.run_experiment(cfg, tmp_path / "ignored")
    for key in ("peak_stress_ratio", "steady_stress_ratio", "final_volumetric_strain",
                "final_void_ratio", "final_axial_strain", "n_frames"):
        assert summary[key] == ref_summary[key], key
    assert_same_run(out, ref_dir)
    assert_same_checkpoint(out / "checkpoint.npz", ref_dir / "checkpoint.npz")
    ra, rb = read_recording(out / "run.rrd"), read_recording(ref_dir / "run.rrd")
    assert {k: v["steps"] for k, v in ra.items()} == {k: v["steps"] for k, v in rb.items()}
    # resuming a finished run only reports it
    assert biaxial.run_experiment(cfg, tmp_path / "x") == summary
    assert not (tmp_path / "ignored").exists() and not (tmp_path / "x").exists()


def test_time_step_is_honoured_by_the_platen_ramp(tmp_path, specimen_200):
    """loading.time_step: the ramp's step count follows the step actually used."""
    default = biaxial.LoadingFactory().build(small_cfg(), specimen_200, None)
    dt = 0.5 * float(default.sim.dt)
    cfg = small_cfg(final_axial_strain=0.003, n_frames=3)
    cfg.loading.time_step = dt
    test = biaxial.LoadingFactory().build(cfg, specimen_200, dt)
    assert test.sim.dt == dt
    assert test.ramp_steps == int(np.ceil(2.0 * test.ramp_strain / (test.strain_rate * dt)))
    assert test.ramp_steps >= 2 * default.ramp_steps - 1
    summary = biaxial.run_experiment(cfg, tmp_path / "run")
    status = json.loads((tmp_path / "run" / "status.json").read_text())
    assert status["dt"] == dt
    assert 0.0 <= summary["final_axial_strain"] - 0.003 < cfg.loading.axial_strain_rate * dt
    # the run is killed inside the ramp and resumed: the ramp continues as it was
    with pytest.raises(biaxial._Kill):
        biaxial.run_experiment(cfg, tmp_path / "killed", kill_after_frames=1)
    biaxial.run_experiment(BiaxialConfig(resume=str(tmp_path / "killed")), tmp_path / "x")
    assert_same_run(tmp_path / "killed", tmp_path / "run")
