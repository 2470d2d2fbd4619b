"""experiments/biaxial.py end to end on the BiaxialTest stand-in: outputs, kill and resume."""

import json

import numpy as np
import pytest

import biaxial
from _config import BiaxialConfig
from biaxial_standin import StandinFactory
from dembench.io import open_series, open_trajectory, read_frame
from dembench.viz.recording import read_recording


def _cfg():
    cfg = BiaxialConfig()
    cfg.specimen.n_particles = 30
    cfg.material.normal_stiffness = 1e8
    cfg.loading.axial_strain_rate = 5.0
    cfg.loading.final_axial_strain = 0.01
    cfg.output.n_frames = 6
    cfg.output.checkpoint_every = 2
    cfg.output.record_every = 2
    cfg.output.progress = False
    return cfg


@pytest.fixture(scope="module")
def unbroken(tmp_path_factory):
    out = tmp_path_factory.mktemp("unbroken")
    summary = biaxial.run_experiment(_cfg(), out, factory=StandinFactory())
    return out, summary


def test_run_directory_holds_every_output(unbroken):
    out, summary = unbroken
    for name in ("config.yaml", "trajectory.nc", "global.nc", "checkpoint.npz", "run.rrd",
                 "biaxial.png", "status.json", "reference.json"):
        assert (out / name).exists(), name
    assert biaxial.load_config(out / "config.yaml") == _cfg()
    with open_series(out / "global.nc") as gs, open_trajectory(out / "trajectory.nc") as ds:
        assert gs.sizes["frame"] == ds.sizes["frame"] == 7
        assert "n_particles: 30" in ds.attrs["config"] == gs.attrs["config"]
        assert gs["stress_ratio"].attrs["units"] == "1"
        assert np.all(np.diff(gs["step"].values) == gs["step"].values[1])
    assert summary["n_frames"] == 7 and np.isfinite(summary["peak_stress_ratio"])
    line = biaxial.summary_line(summary, out)
    for word in ("peak stress ratio", "steady", "final eps_v", "wall", "particle-steps/s"):
        assert word in line
    assert json.loads((out / "status.json").read_text())["done"] is True
    assert read_recording(out / "run.rrd")["/specimen/particles"]["rows"] == 4  # frames 0, 2, 4, 6


def test_killed_run_resumes_to_the_unbroken_result(unbroken, tmp_path):
    ref_dir, ref_summary = unbroken
    out = tmp_path / "run"
    with pytest.raises(biaxial._Kill):
        # frames 1..3 written, checkpoint at 2: frame 3 lies beyond it
        biaxial.run_experiment(_cfg(), out, factory=StandinFactory(), kill_after_frames=3)
    with open_series(out / "global.nc") as gs:
        assert gs.sizes["frame"] == 4
    assert json.loads((out / "status.json").read_text())["checkpoint_frame"] == 2
    cfg = BiaxialConfig(resume=str(out))
    summary = biaxial.run_experiment(cfg, tmp_path / "ignored", factory=StandinFactory())
    for key in ("peak_stress_ratio", "steady_stress_ratio", "final_volumetric_strain",
                "final_void_ratio", "n_frames"):
        assert summary[key] == ref_summary[key], key
    with open_series(out / "global.nc") as a, open_series(ref_dir / "global.nc") as b:
        for name in b.data_vars:
            np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    with open_trajectory(out / "trajectory.nc") as a, open_trajectory(ref_dir / "trajectory.nc") as b:
        assert a.sizes == b.sizes
        for k in range(b.sizes["frame"]):
            fa, fb = read_frame(a, k), read_frame(b, k)
            for key in fb:
                np.testing.assert_array_equal(fa[key], fb[key], err_msg=f"frame {k} {key}")
    ra, rb = read_recording(out / "run.rrd"), read_recording(ref_dir / "run.rrd")
    assert {k: v["steps"] for k, v in ra.items()} == {k: v["steps"] for k, v in rb.items()}
    # resuming a finished run only reports it
    assert biaxial.run_experiment(cfg, tmp_path / "x", factory=StandinFactory()) == summary


def test_resume_of_a_directory_without_checkpoint_says_so(tmp_path):
    with pytest.raises(FileNotFoundError, match="before its first checkpoint"):
        biaxial.run_experiment(BiaxialConfig(resume=str(tmp_path)), tmp_path / "x",
                               factory=StandinFactory())
