"""A real biaxial run killed with SIGKILL (files open mid-frame) resumes to the unbroken result.

The specimen is consolidated (its particles touch from the first step), so what
the checkpoint must carry is all there: contacts and their tangential springs
(friction history), platen forces and positions, the membrane chain.
"""

import json
import os
import signal
import time
from pathlib import Path

import pytest

import biaxial
from _config import BiaxialConfig
from small_runs import assert_same_checkpoint, assert_same_run, small_cfg, start_slow_run
from dembench.io import open_series, open_trajectory, read_frame

KILLABLE = dict(final_axial_strain=0.004, n_frames=8, checkpoint_every=2)


def _cfg():
    return small_cfg(**KILLABLE)


def start_killable(out):
    return start_slow_run(out, **KILLABLE)


def wait_for_checkpoint(proc, out, frame, timeout=180):
    """Wait until the run in ``out`` has checkpointed ``frame`` (or later)."""
    status = Path(out) / "status.json"
    deadline = time.time() + timeout
    while time.time() < deadline:
        if status.exists():
            try:
                if json.loads(status.read_text()).get("checkpoint_frame", 0) >= frame:
                    return
            except json.JSONDecodeError:
                pass
        if proc.poll() is not None:
            pytest.fail(f"the run ended (code {proc.returncode}) before frame {frame}")
        time.sleep(0.02)
    pytest.fail(f"no checkpoint of frame {frame} within {timeout} s")


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_sigkill_mid_run_then_resume_equals_unbroken(tmp_path, caplog):
    out = tmp_path / "killed"
    proc = start_killable(out)
    try:
        wait_for_checkpoint(proc, out, 2)
        time.sleep(0.45)   # let it write a frame or so beyond the checkpoint
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    status = json.loads((out / "status.json").read_text())
    assert not status.get("done") and status["checkpoint_frame"] < 8
    with open_trajectory(out / "trajectory.nc") as ds:
        # the specimen is loaded: contacts between particles and with the platens
        f = read_frame(ds, status["checkpoint_frame"])
        assert (f.contact_j >= 0).sum() > 300 and (f.contact_j < 0).sum() > 10
    with caplog.at_level("WARNING", logger="biaxial"):
        summary = biaxial.run_experiment(BiaxialConfig(resume=str(out)), tmp_path / "unused")
    assert "ended without releasing it" in caplog.text      # the killed holder's stale record
    ref = tmp_path / "ref"
    ref_summary = biaxial.run_experiment(_cfg(), ref)
    assert summary["peak_stress_ratio"] == ref_summary["peak_stress_ratio"]
    assert_same_run(out, ref)
    assert_same_checkpoint(out / "checkpoint.npz", ref / "checkpoint.npz")
    with open_series(ref / "global.nc") as gs:
        # friction, platen forces and membrane were at work in what was compared
        assert gs["sigma1_boundary"].values[-1] > 1.2 * gs["sigma3_boundary"].values[-1]
        assert gs["n_wall_contacts"].values.min() > 10
