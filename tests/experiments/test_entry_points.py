"""The commands the README gives, run as a user runs them (shortened where they simulate).

* ``experiments/biaxial.py`` with the default configuration: the shipped specimen by
  its relative path, from a working directory outside the repository, into
  Hydra's default run folder;
* ``experiments/biaxial.py specimen.path=null ...``: a specimen fabricated by
  pluviation and consolidation, then sheared (slow: ``pytest -m slow``, run by .ci/run);
* ``experiments/deposit.py``;
* ``python -m dembench.verify``: its exit status.
"""

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

import biaxial
from small_runs import ROOT
from dembench.io import open_series

PY = sys.executable


def _run(args, cwd, timeout=600):
    env = dict(os.environ, HYDRA_FULL_ERROR="1")
    proc = subprocess.run([PY, *args], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=timeout)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc


def _only_run_folder(base):
    folders = [p for p in (base / "outputs").glob("*/*") if p.is_dir()]
    assert len(folders) == 1, folders
    return folders[0]


@pytest.mark.heavy
def test_readme_main_job_path(tmp_path):
    """The main job, to 0.1 % instead of 15 %: shipped specimen, relative path, default folder."""
    proc = _run([str(ROOT / "experiments" / "biaxial.py"), "loading.final_axial_strain=0.001",
                 "loading.axial_strain_rate=5", "output.n_frames=2", "output.progress=false"],
                cwd=tmp_path)
    out = _only_run_folder(tmp_path)
    assert out.parent.name == "biaxial"
    assert re.fullmatch(r"\d{4}-\d\d-\d\d_\d\d-\d\d-\d\d_\d+", out.name), out.name   # date_pid
    for name in ("trajectory.nc", "global.nc", "local.nc", "run.rrd", "biaxial.png",
                 "config.yaml", "checkpoint.npz", "specimen.nc", ".hydra/config.yaml",
                 "biaxial.log"):
        assert (out / name).exists(), name
    cfg = biaxial.load_config(out / "config.yaml")
    assert cfg.specimen.path == "data/specimen_1500_delta0_kn3e9.nc"   # relative, as given
    assert cfg.specimen.n_particles == 1500 and cfg.specimen.consolidation_friction == 0.03
    assert "steps of 1500 particles, predicted" in proc.stdout
    assert "biaxial: 1500 particles, peak stress ratio" in proc.stdout
    with open_series(out / "global.nc") as gs:
        ratio, ea = gs["stress_ratio"].values, gs["axial_strain"].values
    dt = json.loads((out / "status.json").read_text())["dt"]
    assert 0.0 <= ea[-1] - 0.001 < 5.0 * dt
    assert abs(ratio[0] - 1.0) < 0.05 and ratio[-1] > 1.5     # loaded from isotropic


@pytest.mark.slow
def test_readme_fabricate_path(tmp_path):
    """specimen.path=null: pluviate, trim, consolidate 40 pentagons, then shear them."""
    proc = _run([str(ROOT / "experiments" / "biaxial.py"), "specimen.path=null",
                 "specimen.n_particles=40", "specimen.delta=30",
                 "loading.final_axial_strain=0.002", "loading.axial_strain_rate=5",
                 "output.n_frames=2", "output.progress=false", f"hydra.run.dir={tmp_path}/run"],
                cwd=tmp_path, timeout=1800)
    out = tmp_path / "run"
    from dembench.specimen import Specimen

    sp = Specimen.load(out / "specimen.nc")
    assert sp.n == 40 and sp.attrs["stage"] == "consolidated" and sp.attrs["converged"] == 1
    assert sp.attrs["delta"] == 30.0
    cfg = biaxial.load_config(out / "config.yaml")
    assert cfg.specimen.path is None and cfg.specimen.delta == 30.0
    assert cfg.specimen.n_particles == 40 and cfg.specimen.height_to_width == 2.2
    with open_series(out / "global.nc") as gs:
        assert gs["n_contacts"].values[0] > 40           # consolidated: the particles touch
        assert gs["stress_ratio"].values[-1] > 1.0
    assert "biaxial: 40 particles" in proc.stdout


@pytest.mark.heavy
def test_deposit_experiment(tmp_path):
    """Pentagons poured into a box settle onto the floor, which then carries their weight."""
    proc = _run([str(ROOT / "experiments" / "deposit.py"), "n_particles=40", "columns=8",
                 "seconds=0.5", "output_every=200", f"hydra.run.dir={tmp_path}/run"],
                cwd=tmp_path)
    out = tmp_path / "run"
    for name in ("deposit.png", "energy.csv", "checkpoint.npz"):
        assert (out / name).exists(), name
    rows = np.genfromtxt(out / "energy.csv", delimiter=",", names=True)
    released = rows["gravitational"][0] - rows["gravitational"][-1]
    assert released > 0
    assert np.max(np.abs(rows["balance_error"])) < 1e-2 * released
    assert rows["kinetic"][-1] < 1e-2 * np.max(rows["kinetic"])        # settled
    line = [x for x in proc.stdout.splitlines() if x.startswith("deposit:")][0]
    floor = float(line.split("floor/weight ")[1].split(";")[0])
    assert floor == pytest.approx(1.0, abs=0.02)
    from dembench.engine import Simulation

    sim = Simulation.from_checkpoint(out / "checkpoint.npz")
    assert sim.n == 40 and sim.step >= rows["step"][-1]
    assert sim.time == pytest.approx(0.5, abs=sim.dt)


def test_verify_exit_status_is_one_on_a_failure(tmp_path):
    code = ("import sys\nfrom dembench import verify\n"
            "def broken(quick=False):\n"
            "    return [verify.Comparison('a case that fails', 1.0, 0.0, 1.0, 1e-3)]\n"
            "verify.CASES[:] = [verify.free_fall, broken]\n"
            "sys.exit(verify.main(['--quick']))\n")
    proc = subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1
    assert "a case that fails" in proc.stdout and "NO" in proc.stdout
    assert "3 passed, 1 failed" in proc.stdout      # free fall has three rows


@pytest.mark.slow
def test_verify_module_exits_zero_when_every_case_passes(tmp_path):
    proc = _run(["-m", "dembench.verify", "--quick"], cwd=tmp_path, timeout=1800)
    assert " 0 failed" in proc.stdout
