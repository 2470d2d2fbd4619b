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
from small_runs import small_cfg  # noqa: E402


def _cfg(analysis=True):
    """The real experiment on the 200-pentagon test specimen (tests/experiments/small_runs.py)."""
    return small_cfg(final_axial_strain=0.004, n_frames=4, output__analysis=analysis,
                     output__figure=True, output__recording=True)


@pytest.mark.filterwarnings("ignore:run analysis")
def test_main_job_analyses_after_the_run_and_on_resume(tmp_path):
    out = tmp_path / "run"
    biaxial.run_experiment(_cfg(), out)
    status = json.loads((out / "analysis.json").read_text())
    assert (out / "local.nc").exists() and sorted(status["outputs"]) == ["biaxial.png", "local.nc", "run.rrd"]
    assert status["n_frames"] == 5
    # a finished run resumed without local.nc (e.g. killed during the analysis) gets it back
    (out / "local.nc").unlink()
    biaxial.run_experiment(BiaxialConfig(resume=str(out)), tmp_path / "unused")
    assert (out / "local.nc").exists()


def test_output_analysis_false_skips_it(tmp_path):
    out = tmp_path / "run"
    biaxial.run_experiment(_cfg(analysis=False), out)
    assert (out / "trajectory.nc").exists()
    assert not (out / "local.nc").exists() and not (out / "analysis.json").exists()
