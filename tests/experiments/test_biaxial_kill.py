"""A run killed with SIGKILL (files left open mid-run) resumes to the unbroken result."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import biaxial
from _config import BiaxialConfig
from biaxial_standin import StandinFactory
from dembench.io import open_series, open_trajectory, read_frame

HERE = Path(__file__).resolve().parent

SCRIPT = textwrap.dedent("""
    import sys, time
    sys.path[:0] = [{here!r}, {experiments!r}]
    import biaxial
    from biaxial_standin import StandinFactory, StandinBiaxialTest
    from test_biaxial_run import _cfg

    class Slow(StandinFactory):
        def build(self, cfg, specimen, dt):
            test = super().build(cfg, specimen, dt)
            run = test.run
            def slow(n, triggers=(), **kw):
                time.sleep(0.25)
                return run(n, triggers, **kw)
            test.run = slow
            return test

    biaxial.run_experiment(_cfg(), {out!r}, factory=Slow())
""")


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_sigkill_mid_run_then_resume(tmp_path):
    from test_biaxial_run import _cfg

    out = tmp_path / "killed"
    code = SCRIPT.format(here=str(HERE), experiments=str(HERE.parents[1] / "experiments"),
                         out=str(out))
    proc = subprocess.Popen([sys.executable, "-c", code])
    status = out / "status.json"
    deadline = time.time() + 90
    try:
        while time.time() < deadline:
            if status.exists():
                try:
                    if json.loads(status.read_text()).get("checkpoint_frame", 0) >= 2:
                        break
                except json.JSONDecodeError:
                    pass
            if proc.poll() is not None:
                pytest.fail(f"the run ended (code {proc.returncode}) before it could be killed")
            time.sleep(0.02)
        time.sleep(0.3)   # let it write a frame or so beyond the checkpoint
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert not json.loads(status.read_text()).get("done")
    summary = biaxial.run_experiment(BiaxialConfig(resume=str(out)), tmp_path / "unused",
                                     factory=StandinFactory())
    ref = tmp_path / "ref"
    ref_summary = biaxial.run_experiment(_cfg(), ref, factory=StandinFactory())
    assert summary["peak_stress_ratio"] == ref_summary["peak_stress_ratio"]
    with open_series(out / "global.nc") as a, open_series(ref / "global.nc") as b:
        for name in b.data_vars:
            np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    with open_trajectory(out / "trajectory.nc") as a, open_trajectory(ref / "trajectory.nc") as b:
        assert a.sizes == b.sizes
        fa, fb = read_frame(a, -1), read_frame(b, -1)
        for key in fb:
            np.testing.assert_array_equal(fa[key], fb[key], err_msg=key)
