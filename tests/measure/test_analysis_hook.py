"""The main job runs the analysis after the run and on resume (output.analysis), and not when off."""

import json
import os
import sys

import pytest

HERE = os.path.dirname(__file__)
sys.path.insert(0, os.path.join(HERE, "..", "experiments"))
sys.path.insert(0, os.path.join(HERE, "..", "..", "experiments"))

import biaxial  # noqa: E402
from _config import BiaxialConfig  # noqa: E402
from biaxial_standin import StandinFactory  # noqa: E402


def _cfg(analysis=True):
    cfg = BiaxialConfig()
    cfg.specimen.n_particles = 30
    cfg.material.normal_stiffness = 1e8
    cfg.loading.axial_strain_rate = 5.0
    cfg.loading.final_axial_strain = 0.01
    cfg.output.n_frames = 4
    cfg.output.checkpoint_every = 2
    cfg.output.progress = False
    cfg.output.analysis = analysis
    return cfg


@pytest.mark.filterwarnings("ignore:run analysis")
def test_main_job_analyses_after_the_run_and_on_resume(tmp_path):
    out = tmp_path / "run"
    biaxial.run_experiment(_cfg(), out, factory=StandinFactory())
    status = json.loads((out / "analysis.json").read_text())
    assert (out / "local.nc").exists() and sorted(status["outputs"]) == ["biaxial.png", "local.nc", "run.rrd"]
    assert status["n_frames"] == 5
    # a finished run resumed without local.nc (e.g. killed during the analysis) gets it back
    (out / "local.nc").unlink()
    biaxial.run_experiment(BiaxialConfig(resume=str(out)), tmp_path / "unused", factory=StandinFactory())
    assert (out / "local.nc").exists()


def test_output_analysis_false_skips_it(tmp_path):
    out = tmp_path / "run"
    biaxial.run_experiment(_cfg(analysis=False), out, factory=StandinFactory())
    assert (out / "trajectory.nc").exists()
    assert not (out / "local.nc").exists() and not (out / "analysis.json").exists()
