"""Fault injection: every way issue 12 found to lose, mix or misrecord a run's data, reproduced.

Each test injects the fault into a real run of the 200-pentagon specimen and checks
three things: nothing already written is lost, nothing of two runs or two
configurations is mixed, and the message names the file or key, says what happened
and what to do. The numbers in the test names follow the items of issue 12.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import biaxial
from _config import BiaxialConfig, ConfigError
from small_runs import (ROOT, SPECIMEN_200, assert_same_run, files_state, small_cfg,
                        start_slow_run)
from dembench.io import RunFileError, RunFolderBusy, open_series, open_trajectory, read_frame

HERE = Path(__file__).resolve().parent
SCRIPT = str(ROOT / "experiments" / "biaxial.py")


class NoSimulation(biaxial.LoadingFactory):
    def specimen(self, cfg, loaded, progress=None):
        raise AssertionError("a specimen was made before the configuration was checked")

    def build(self, cfg, specimen, dt):
        raise AssertionError("a test was built before the configuration was checked")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The unbroken run of small_cfg()."""
    out = tmp_path_factory.mktemp("reference")
    return out, biaxial.run_experiment(small_cfg(), out)


@pytest.fixture(scope="module")
def killed_template(tmp_path_factory):
    """small_cfg() killed after frame 3 (frames 0-3 on disk, checkpoints at frames 0 and 2)."""
    out = tmp_path_factory.mktemp("killed") / "run"
    with pytest.raises(biaxial._Kill):
        biaxial.run_experiment(small_cfg(), out, kill_after_frames=3)
    return out


@pytest.fixture
def killed(killed_template, tmp_path):
    out = tmp_path / "killed"
    shutil.copytree(killed_template, out)
    return out


def resume(folder, **kw):
    return biaxial.run_experiment(BiaxialConfig(resume=str(folder)), folder.parent / "unused",
                                  **kw)


# --------------------------------------------------------------------------- 1 specimen file

@pytest.mark.parametrize("key, value, fixed", [
    ("n_particles", 300, "200"), ("delta", 45.0, "0.0"), ("height_to_width", 3.0, "2.2"),
    ("consolidation_friction", 0.1, "0.03"), ("size_range", [0.5, 1.5], "[0.6, 1.4]"),
])
def test_1_keys_the_specimen_file_fixes_are_refused_naming_both(tmp_path, key, value, fixed):
    cfg = small_cfg()
    setattr(cfg.specimen, key, value)
    with pytest.raises(ConfigError) as info:
        biaxial.run_experiment(cfg, tmp_path / "run", factory=NoSimulation())
    msg = str(info.value)
    assert f"specimen.{key} = {value!r}" in msg and fixed in msg and str(SPECIMEN_200) in msg
    assert "specimen.path=null" in msg                       # what to do
    assert sorted(os.listdir(tmp_path / "run")) == [".lock"]  # nothing written


def test_1_stiffness_other_than_the_consolidation_one_is_refused(tmp_path):
    cfg = small_cfg()
    cfg.material.normal_stiffness = 2e9
    with pytest.raises(ConfigError, match=r"material.normal_stiffness = 2000000000.0, but the "
                                          r"specimen file .* was consolidated with 1000000000.0"):
        biaxial.run_experiment(cfg, tmp_path / "run", factory=NoSimulation())


@pytest.fixture(scope="module")
def light(tmp_path_factory):
    """small_cfg() with material.density = 1000 (the file's particles have 2650)."""
    out = tmp_path_factory.mktemp("light")
    cfg = small_cfg()
    cfg.material.density = 1000.0
    return out, biaxial.run_experiment(cfg, out)


def test_1_density_applies_to_the_loaded_specimen_and_is_recorded(light, reference,
                                                                   specimen_200):
    out, _ = light
    from dembench.specimen import Specimen

    assert np.all(specimen_200.density == 2650.0)
    assert np.all(Specimen.load(out / "specimen.nc").density == 1000.0)
    assert biaxial.load_config(out / "config.yaml").material.density == 1000.0
    with open_trajectory(out / "trajectory.nc") as ds:
        assert np.all(ds["density"].values == 1000.0)
        assert "density: 1000.0" in ds.attrs["config"]
        light_last = read_frame(ds, -1)
    with open_trajectory(reference[0] / "trajectory.nc") as ds:
        heavy_last = read_frame(ds, -1)
    # lighter particles: another time step, another trajectory (they used to be bitwise equal)
    a = json.loads((out / "status.json").read_text())["dt"]
    b = json.loads((reference[0] / "status.json").read_text())["dt"]
    assert a == pytest.approx(b * np.sqrt(1000.0 / 2650.0), rel=0.02)   # dt ~ sqrt(mass)
    assert not np.array_equal(light_last.positions, heavy_last.positions)


def test_1_config_yaml_records_what_the_file_holds(reference, specimen_200):
    stored = biaxial.load_config(reference[0] / "config.yaml").specimen
    a = specimen_200.attrs
    assert (stored.n_particles, stored.delta, stored.spread, stored.seed) == \
        (200, a["delta"], a["spread"], a["seed"])
    assert stored.size_range == [a["size_min"], a["size_max"]]
    assert stored.consolidation_friction == a["consolidation_friction"] == 0.03


@pytest.mark.parametrize("path, why", [("no/such/specimen.nc", "no such file"),
                                       ("pyproject.toml", "cannot be loaded")])
def test_8_bad_specimen_path_names_the_key(tmp_path, path, why):
    cfg = small_cfg()
    cfg.specimen.path = path
    with pytest.raises(ConfigError) as info:
        biaxial.run_experiment(cfg, tmp_path / "run", factory=NoSimulation())
    msg = str(info.value)
    assert f"specimen.path = {path!r}" in msg and why in msg and "null to fabricate" in msg


# --------------------------------------------------------------------------- 2 two processes

@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="needs SIGSTOP")
def test_2_8_a_second_process_is_refused_and_touches_nothing(tmp_path, reference):
    from test_biaxial_kill import wait_for_checkpoint

    out = tmp_path / "run"
    proc = start_slow_run(out)
    try:
        wait_for_checkpoint(proc, out, 0)
        os.kill(proc.pid, signal.SIGSTOP)          # frozen while the others try
        before = files_state(out)
        with pytest.raises(RunFolderBusy) as info:
            biaxial.run_experiment(small_cfg(), out)           # a new run in the same folder
        assert f"pid {proc.pid}" in str(info.value) and "hydra.run.dir" in str(info.value)
        with pytest.raises(RunFolderBusy):
            resume(out)                                        # resuming a live run
        with pytest.raises(RunFolderBusy):
            biaxial.run_experiment(small_cfg(overwrite=True), out)
        assert files_state(out) == before
        os.kill(proc.pid, signal.SIGCONT)
        assert proc.wait(timeout=300) == 0
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGCONT)
            proc.kill()
            proc.wait()
    assert_same_run(out, reference[0])                         # the first run is whole


# --------------------------------------------------------------------------- 3 overwrite

def test_3_a_finished_or_started_folder_is_not_reused(tmp_path, reference, killed):
    done = tmp_path / "done"
    shutil.copytree(reference[0], done)
    for folder, state in ((done, "a finished run"), (killed, "a started run (checkpoint at "
                                                             "frame 2 of 4)")):
        before = files_state(folder)
        with pytest.raises(RunFileError) as info:
            biaxial.run_experiment(small_cfg(), folder)
        msg = str(info.value)
        assert state in msg and "overwrite=true" in msg and f"resume={folder}" in msg
        assert files_state(folder) == before


def test_3_overwrite_replaces_every_file_of_the_old_run(tmp_path, reference, light):
    """The old run's specimen.nc used to survive; a later resume then rebuilt the wrong test."""
    folder = tmp_path / "run"
    shutil.copytree(reference[0], folder)
    (folder / ".hydra").mkdir()
    (folder / ".hydra" / "overrides.yaml").write_text("- old=1\n")
    old_log = (folder / "biaxial.log").read_text()
    cfg = small_cfg(overwrite=True)
    cfg.material.density = 1000.0
    with pytest.raises(biaxial._Kill):
        biaxial.run_experiment(cfg, folder, kill_after_frames=2)
    from dembench.specimen import Specimen

    assert np.all(Specimen.load(folder / "specimen.nc").density == 1000.0)
    # the old run's log is kept aside, its command record (an API run has none) is gone
    assert (folder / "biaxial.log.prev").read_text().startswith(old_log)
    new_log = (folder / "biaxial.log").read_text()
    assert old_log not in new_log and "steps of 200 particles, predicted" in new_log
    assert not (folder / ".hydra").exists()
    resume(folder)
    assert_same_run(folder, light[0])


# --------------------------------------------------------------------------- 4 edited config

def test_4_an_edited_config_is_refused_on_resume_naming_the_keys(killed, reference):
    path = killed / "config.yaml"
    original = path.read_text()
    edited = original.replace("friction: 0.577", "friction: 0.3").replace(
        "axial_strain_rate: 5.0", "axial_strain_rate: 2.0")
    assert edited != original
    path.write_text(edited)
    before = files_state(killed)
    with pytest.raises(ConfigError) as info:
        resume(killed)
    msg = str(info.value)
    assert "material.friction: 0.577 -> 0.3" in msg
    assert "loading.axial_strain_rate: 5.0 -> 2.0" in msg and "Restore config.yaml" in msg
    assert files_state(killed) == before
    path.write_text(original)
    resume(killed)
    assert_same_run(killed, reference[0])


def test_4_a_replaced_specimen_file_is_refused_on_resume(killed, reference):
    """The resumed test is rebuilt from specimen.nc: another specimen there is refused."""
    own = (killed / "specimen.nc").read_bytes()
    shutil.copyfile(ROOT / "tests" / "data" / "specimen_200_seed1.nc", killed / "specimen.nc")
    before = files_state(killed)
    with pytest.raises(RunFileError) as info:
        resume(killed)
    assert "specimen.nc" in str(info.value) and "not the specimen this run started from" \
        in str(info.value)
    assert files_state(killed) == before
    (killed / "specimen.nc").write_bytes(own)
    resume(killed)
    assert_same_run(killed, reference[0])


# --------------------------------------------------------------------------- 5 final strain

@pytest.mark.parametrize("final", [0.0012, 0.0051])
def test_5_the_run_ends_at_the_final_strain_within_one_step(tmp_path, final):
    """0.0012 ends inside the platens' speed ramp (2e-3), 0.0051 past it."""
    cfg = small_cfg(final_axial_strain=final, n_frames=3)
    summary = biaxial.run_experiment(cfg, tmp_path / "run")
    dt = json.loads((tmp_path / "run" / "status.json").read_text())["dt"]
    assert 0.0 <= summary["final_axial_strain"] - final < cfg.loading.axial_strain_rate * dt


# --------------------------------------------------------------------------- 6, 9 absurd values

@pytest.mark.parametrize("path, value, name", [
    ("material.normal_stiffness", 1e300, "material.normal_stiffness"),
    ("loading.sigma3", 1e300, "loading.sigma3"),
    ("material.friction", 1e300, "material.friction"),
    ("specimen.n_particles", 10 ** 9, "specimen.n_particles"),
    ("material.density", 1e300, "material.density"),
    ("material.density", 1e-3, "material.density"),
    ("specimen.height_to_width", 1e6, "specimen.height_to_width"),
    ("loading.sigma3", 1e7, "material.normal_stiffness / loading.sigma3"),
])
def test_6_9_absurd_values_are_refused_naming_the_key(tmp_path, path, value, name):
    cfg = BiaxialConfig()                        # fabrication: every key is the config's
    group, key = path.split(".")
    setattr(getattr(cfg, group), key, value)
    with pytest.raises(ConfigError) as info:
        biaxial.run_experiment(cfg, tmp_path / "run", factory=NoSimulation())
    msg = str(info.value)
    assert f"{name} = " in msg and "allowed range" in msg
    if key == "density":
        assert "axial_strain_rate" not in msg            # no longer blamed on the strain rate


def test_6_a_run_predicted_beyond_the_bound_is_refused(tmp_path):
    cfg = BiaxialConfig()
    cfg.specimen.n_particles = 1_000_000
    cfg.loading.final_axial_strain = 0.5
    cfg.loading.axial_strain_rate = 0.05
    with pytest.raises(ConfigError) as info:
        biaxial.run_experiment(cfg, tmp_path / "run", factory=NoSimulation())
    msg = str(info.value)
    assert "steps of 1000000 particles, predicted" in msg and "days" in msg
    assert "beyond max_predicted_days = 7.0" in msg and "null: no bound" in msg


def test_6_the_prediction_is_stated_before_the_run_and_the_bound_is_configurable(tmp_path,
                                                                                  caplog):
    with pytest.raises(ConfigError, match="max_predicted_days = 1e-09"):
        biaxial.run_experiment(small_cfg(max_predicted_days=1e-9), tmp_path / "a")
    with caplog.at_level("INFO", logger="biaxial"):
        biaxial.run_experiment(small_cfg(max_predicted_days=None, n_frames=2), tmp_path / "b")
    status = json.loads((tmp_path / "b" / "status.json").read_text())
    assert f"{status['predicted_steps']} steps of 200 particles, predicted" in caplog.text
    # the prediction is the schedule: within a ramp chunk of the steps run
    assert abs(status["checkpoint_step"] - status["predicted_steps"]) <= 100
    # and the rate measured after the first frame (it carries compilation) is stated
    line = [x for x in caplog.text.splitlines() if "1 frame(s) after the first ran at" in x]
    assert len(line) == 1 and "M per CPU-second" in line[0] and "left at that rate" in line[0]


def test_6_the_prediction_is_measured_on_a_copy_that_leaves_the_run_untouched(
        tmp_path, monkeypatch, caplog):
    """The start-up probe times steps of a throw-away test: the run is the one without it."""
    from _config import Throughput

    with caplog.at_level("INFO", logger="biaxial"):
        biaxial.run_experiment(small_cfg(), tmp_path / "probed")
    status = json.loads((tmp_path / "probed" / "status.json").read_text())
    assert "measured over" in caplog.text and "at start-up" in caplog.text
    assert status["predicted_time"] > 0.0 and status["predicted_cpu_time"] > 0.0

    built = []
    monkeypatch.setattr(biaxial, "measure_throughput",
                        lambda *a, **k: built.append(a) or Throughput(200, 10, 1e-3, 1e-3))
    biaxial.run_experiment(small_cfg(), tmp_path / "unprobed")
    assert len(built) == 1
    status = json.loads((tmp_path / "unprobed" / "status.json").read_text())
    assert status["predicted_time"] == pytest.approx(status["predicted_steps"] * 1e-3)
    assert_same_run(tmp_path / "probed", tmp_path / "unprobed")


def test_initial_void_ratio_of_a_specimen_is_the_runs_first_void_ratio(reference):
    from dembench.specimen import Specimen, initial_void_ratio

    with open_series(reference[0] / "global.nc") as ds:
        e0 = float(ds["void_ratio"].values[0])
        interior = float(ds["void_ratio_interior"].values[0])
    sp = Specimen.load(SPECIMEN_200)
    assert initial_void_ratio(sp) == pytest.approx(e0, rel=1e-12)
    assert initial_void_ratio(sp, "interior") == pytest.approx(interior, rel=1e-12)


def test_6_a_measured_step_cost_scales_its_per_particle_part_with_the_number():
    from _config import PREDICTED_SECONDS_PER_STEP, Throughput, predicted_seconds

    t = Throughput(1000, 100, wall=2e-3, cpu=1e-3)
    fixed = PREDICTED_SECONDS_PER_STEP
    assert t.per_step(1000) == pytest.approx((2e-3, 1e-3))
    assert t.per_step(4000)[0] == pytest.approx(fixed + 4 * (2e-3 - fixed))
    assert t.per_step(4000)[1] == pytest.approx(fixed + 4 * (1e-3 - fixed))
    assert predicted_seconds(4000, 10, t) == pytest.approx(10 * t.per_step(4000)[0])
    framed = Throughput(1000, 100, wall=2e-3, cpu=1e-3, frame_wall=0.1, frame_cpu=0.05)
    assert framed.seconds(2000, 10, n_frames=3) == pytest.approx(
        (10 * framed.per_step(2000)[0] + 3 * 2 * 0.1, 10 * framed.per_step(2000)[1] + 3 * 2 * 0.05))
    assert predicted_seconds(2000, 10, framed, 3) == framed.seconds(2000, 10, 3)[0]
    # a step cheaper than the assumed fixed part: half of it is taken as fixed
    tiny = Throughput(10, 100, wall=1e-4, cpu=1e-4)
    assert tiny.per_step(20)[0] == pytest.approx(5e-5 + 2 * 5e-5)
    assert "M particle-steps/s" in t.text() and "100 steps" in t.text()


# --------------------------------------------------------------------------- 7 Hydra's record

def _cli(*args, cwd=None, timeout=300):
    env = dict(os.environ, HYDRA_FULL_ERROR="0")
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True,
                          env=env, timeout=timeout, cwd=cwd)


def test_7_9_resume_leaves_the_hydra_record_and_refuses_overrides(tmp_path):
    run = tmp_path / "run"
    args = [f"specimen.path={SPECIMEN_200}", "material.normal_stiffness=1e9",
            "loading.axial_strain_rate=5",
            "loading.final_axial_strain=0.001", "output.n_frames=2", "output.figure=false",
            "output.recording=false", "output.progress=false", f"hydra.run.dir={run}"]
    first = _cli(*args)
    assert first.returncode == 0, first.stderr
    hydra = files_state(run / ".hydra")
    assert sorted(hydra) == ["config.yaml", "hydra.yaml", "overrides.yaml"]
    assert "loading.final_axial_strain=0.001" in hydra["overrides.yaml"].decode()
    refused = _cli(f"resume={run}", "material.friction=0.3")
    assert refused.returncode != 0
    assert "other overrides are not allowed" in refused.stderr + refused.stdout
    (run / "status.json").unlink()       # resume for real: from the last checkpoint
    again = _cli(f"resume={run}")
    assert again.returncode == 0, again.stderr
    assert json.loads((run / "status.json").read_text())["done"] is True
    assert files_state(run / ".hydra") == hydra
    log = (run / "biaxial.log").read_text()
    assert log.count("steps of 200 particles, predicted") == 1 and "resumed at frame 2" in log


# --------------------------------------------------------------------------- 8 file faults

def test_8_damaged_checkpoint_falls_back_to_the_previous_one(killed, reference, caplog):
    ck = killed / "checkpoint.npz"
    data = bytearray(ck.read_bytes())
    data[len(data) // 2] ^= 0xFF
    ck.write_bytes(bytes(data))
    with caplog.at_level("WARNING", logger="biaxial"):
        resume(killed)
    assert "checkpoint.npz is damaged" in caplog.text
    assert "resuming from checkpoint.prev.npz at frame 0" in caplog.text
    assert_same_run(killed, reference[0])


def test_8_no_usable_checkpoint_names_them_and_says_what_to_do(killed):
    for name in ("checkpoint.npz", "checkpoint.prev.npz"):
        p = killed / name
        p.write_bytes(p.read_bytes()[:1000])
    before = files_state(killed)
    with pytest.raises(RunFileError) as info:
        resume(killed)
    msg = str(info.value)
    assert "checkpoint.npz is damaged or truncated" in msg
    assert "checkpoint.prev.npz is damaged or truncated" in msg
    assert "4 frames on disk" in msg and "overwrite=true" in msg
    assert files_state(killed) == before


def test_8_deleted_checkpoints_are_not_mistaken_for_an_early_stop(killed):
    for name in ("checkpoint.npz", "checkpoint.prev.npz"):
        (killed / name).unlink()
    with pytest.raises(RunFileError, match="holds no checkpoint although 4 frames are on disk"):
        resume(killed)


def test_8_empty_status_json_is_rebuilt_from_the_checkpoint(killed, reference, caplog):
    (killed / "status.json").write_text("")
    with caplog.at_level("WARNING", logger="biaxial"):
        resume(killed)
    assert "status.json: unreadable (JSONDecodeError" in caplog.text
    assert_same_run(killed, reference[0])
    assert json.loads((killed / "status.json").read_text())["done"] is True


def test_8_damaged_netcdf_file_is_named(killed):
    p = killed / "global.nc"
    p.write_bytes(p.read_bytes()[:3000])
    with pytest.raises(RunFileError) as info:
        resume(killed)
    msg = str(info.value)
    assert str(p) in msg and "cannot be read" in msg and "damaged or truncated" in msg


def test_8_no_room_on_the_disk_stops_the_run_cleanly(killed, reference, monkeypatch):
    import dembench.io.runfolder as rf

    real = rf.shutil.disk_usage
    monkeypatch.setattr(rf.shutil, "disk_usage",
                        lambda p: real(p)._replace(free=5 << 20))    # 5 MB free
    before = {p: files_state(killed)[p] for p in ("global.nc", "trajectory.nc")}
    with pytest.raises(RunFileError) as info:
        resume(killed)
    msg = str(info.value)
    assert "no room for frame 3" in msg and "MB free on its disk" in msg
    assert "nothing was written, the file is intact" in msg
    assert f"Free space on that disk, then resume with resume={killed}" in msg
    for name in before:      # readable: the frames up to the checkpoint are all there
        with open_series(killed / name) as ds:
            assert ds.sizes["frame"] == 3
    monkeypatch.undo()
    resume(killed)
    assert_same_run(killed, reference[0])


LIMITED = textwrap.dedent("""
    import resource, signal, sys
    sys.path[:0] = [{here!r}, {experiments!r}]
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)     # a write past the limit fails (EFBIG)
    resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, resource.RLIM_INFINITY))
    import biaxial
    from small_runs import small_cfg
    biaxial.run_experiment(small_cfg(), {out!r})
""")


@pytest.mark.parametrize("limit, where, todo", [
    (4_000_000, "trajectory.nc: frame", "Raise the limit, then resume with resume="),
    (1_500_000, "global.nc: the file's header", "Raise the limit, then start it again with "
                                                "overwrite=true")])
def test_8_a_file_that_cannot_grow_stops_the_run_cleanly(tmp_path, reference, limit, where,
                                                         todo):
    """A real write limit (ulimit -f): an HDF5 write failing half way would make the whole
    file unreadable, so the writers refuse the frame before writing any of it."""
    out = tmp_path / "run"
    code = LIMITED.format(here=str(HERE), experiments=str(ROOT / "experiments"), out=str(out),
                          limit=limit)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode != 0
    assert where in proc.stderr and "file-size limit" in proc.stderr, proc.stderr
    assert todo in proc.stderr
    for name in ("global.nc", "trajectory.nc"):
        if (out / name).exists():
            with open_series(out / name) as ds:         # readable, whatever it holds
                assert ds.sizes["frame"] >= 0
    if (out / "checkpoint.npz").exists():
        resume(out)
    else:         # stopped at frame 0: no checkpoint, so it is started anew
        with pytest.raises(RunFileError, match="stopped before its first one"):
            resume(out)
        biaxial.run_experiment(small_cfg(overwrite=True), out)
    assert_same_run(out, reference[0])


# --------------------------------------------------------------------------- 9 smaller ones

def test_9_simulation_run_refuses_a_fractional_step_count(specimen_200):
    sim = biaxial.LoadingFactory().build(small_cfg(), specimen_200, None).sim
    with pytest.raises(ValueError, match=r"n_steps = 10.7: allowed range integers in"):
        sim.run(10.7)
    assert sim.step == 0
    sim.run(3.0)
    assert sim.step == 3


def test_9_recording_ids_are_unique_across_folders_of_the_same_name(tmp_path):
    ids = []
    for sweep in ("a", "b"):
        out = tmp_path / sweep / "0"             # job "0" of two sweeps
        biaxial.run_experiment(small_cfg(n_frames=2, output__recording=True), out)
        run_id = json.loads((out / "status.json").read_text())["run_id"]
        assert run_id.encode() in (out / "run.rrd").read_bytes()
        with open_series(out / "global.nc") as gs:
            assert gs.attrs["run_id"] == run_id
        ids.append(run_id)
    assert ids[0] != ids[1]


def test_9_run_and_sweep_folders_carry_the_launching_pid():
    from hydra import compose, initialize_config_dir

    from _config import register

    register()
    biaxial._register_resolvers()
    with initialize_config_dir(version_base="1.3", config_dir=str(ROOT / "conf")):
        cfg = compose("biaxial", return_hydra_config=True)
    assert cfg.hydra.run.dir.endswith(f"_{os.getpid()}")
    assert cfg.hydra.sweep.dir.endswith(f"_{os.getpid()}")


def test_9_a_sweep_is_validated_before_any_member_runs(tmp_path):
    sweep = tmp_path / "sweep"
    proc = _cli("-m", f"specimen.path={SPECIMEN_200}", "material.normal_stiffness=1e9",
                "loading.final_axial_strain=0.001",
                "output.n_frames=2", "loading.sigma3=1e5,-1", f"hydra.sweep.dir={sweep}")
    out = proc.stderr + proc.stdout
    assert proc.returncode != 0
    assert "1 of the 2 sweep members are invalid; none was run" in out
    assert "member 1 (loading.sigma3=-1)" in out and "loading.sigma3 = -1.0" in out
    assert not list(sweep.rglob("global.nc"))
