"""The main job runs the analysis after the run and on resume (output.analysis), and not when off."""

import json
import os
import sys

import pytest

HERE = os.path.dirname(__file__)
sys.path.insert(0, os.path.join(HERE, "..", "experiments"))
sys.path.insert(0, os.path.join(HERE, "..", "..", "experiments"))

import analyse  # noqa: E402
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


@pytest.mark.filterwarnings("ignore:run analysis")
def test_analyse_command_holds_the_folder_and_takes_only_finished_runs(tmp_path, capsys):
    from dembench.io.runfolder import RunLock

    out = tmp_path / "run"
    biaxial.run_experiment(_cfg(analysis=False), out)
    args = [str(out), "--no-figure", "--no-recording", "--no-progress"]
    with RunLock(out):                                   # e.g. the run itself, still going
        assert analyse.main(args) == 2
    assert "in use by" in capsys.readouterr().err and not (out / "local.nc").exists()
    status = json.loads((out / "status.json").read_text())
    (out / "status.json").write_text(json.dumps(dict(status, done=False)))
    assert analyse.main(args) == 2
    assert "has not finished" in capsys.readouterr().err and not (out / "local.nc").exists()
    (out / "status.json").write_text(json.dumps(status))
    assert analyse.main(args) == 0 and (out / "local.nc").exists()
