"""Helpers of the experiment tests: a short real run, and comparisons of run folders.

``tests/data/specimen_200.nc`` is a 200-pentagon specimen made by the library
(``python tests/data/make_specimen_200.py``: pluviated, trimmed to H/W 2.2 and
consolidated to 100 kPa, so its particles touch); every experiment test runs on
it, through the same code path as the README's main job.
"""

import dataclasses
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SPECIMEN_200 = ROOT / "tests" / "data" / "specimen_200.nc"


SLOW_RUN = textwrap.dedent("""
    import sys, time
    sys.path[:0] = [{here!r}, {experiments!r}]
    import biaxial
    from small_runs import small_cfg

    class Slow(biaxial.LoadingFactory):
        def build(self, cfg, specimen, dt):
            test = super().build(cfg, specimen, dt)
            run = test.run
            def slow(n, triggers=(), **kw):
                time.sleep(0.3)
                return run(n, triggers, **kw)
            test.run = slow
            return test

    biaxial.run_experiment(small_cfg(**{kw!r}), {out!r}, factory=Slow())
""")


def start_slow_run(out, **kw) -> subprocess.Popen:
    """small_cfg(**kw) run in another process, 0.3 s of sleep per frame: time to kill it."""
    code = SLOW_RUN.format(here=str(Path(__file__).resolve().parent),
                           experiments=str(ROOT / "experiments"), kw=kw, out=str(out))
    return subprocess.Popen([sys.executable, "-c", code])


def small_cfg(final_axial_strain=0.002, n_frames=4, checkpoint_every=2, **kw):
    """A short run of the real experiment on the 200-pentagon specimen (a few seconds)."""
    from _config import BiaxialConfig

    cfg = BiaxialConfig()
    cfg.specimen.path = str(SPECIMEN_200)
    cfg.material.normal_stiffness = 1e9          # the stiffness the test specimen was made at
    cfg.loading.safety_factor = 0.35             # the step these runs were written for
    cfg.loading.axial_strain_rate = 5.0          # inertial number 8e-3
    cfg.loading.final_axial_strain = final_axial_strain
    cfg.output.n_frames = n_frames
    cfg.output.checkpoint_every = checkpoint_every
    cfg.output.progress = False
    cfg.output.figure = False
    cfg.output.recording = False
    cfg.output.analysis = False                  # tests/measure/test_analysis_hook.py runs it
    for key, value in kw.items():
        group, name = key.split("__") if "__" in key else (None, key)
        setattr(getattr(cfg, group) if group else cfg, name, value)
    return cfg


def files_state(folder) -> dict:
    """{relative path: bytes} of every file in ``folder`` (to show that nothing changed)."""
    folder = Path(folder)
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def assert_same_run(a, b, frames=True):
    """Two run folders hold bitwise the same frames and measures (not the wall times)."""
    from dembench.io import open_series, open_trajectory, read_frame

    with open_series(Path(a) / "global.nc") as x, open_series(Path(b) / "global.nc") as y:
        assert x.sizes == y.sizes
        for name in y.data_vars:
            np.testing.assert_array_equal(x[name].values, y[name].values, err_msg=name)
    if frames:
        with open_trajectory(Path(a) / "trajectory.nc") as x, \
                open_trajectory(Path(b) / "trajectory.nc") as y:
            assert x.sizes == y.sizes
            for k in range(y.sizes["frame"]):
                fx, fy = read_frame(x, k), read_frame(y, k)
                for field in dataclasses.fields(fy):
                    np.testing.assert_equal(getattr(fx, field.name), getattr(fy, field.name),
                                            err_msg=f"frame {k} {field.name}")


def assert_same_checkpoint(a, b):
    """The final simulation states (contacts, tangential springs, platens...) are bitwise equal."""
    with np.load(a) as x, np.load(b) as y:
        assert sorted(x.files) == sorted(y.files)
        for key in y.files:
            if key not in ("meta", "run_meta"):
                np.testing.assert_array_equal(x[key], y[key], err_msg=key)
        ma, mb = (json.loads(str(z["meta"])) for z in (x, y))
        for m in (ma, mb):
            # the walls' construction points: a resumed simulation is constructed where the
            # walls were at the checkpoint (their current position is the array wall_point)
            for w in m["walls"]:
                del w["point"]
        assert ma == mb
        ra, rb = (json.loads(str(z["run_meta"])) for z in (x, y))
        for r in (ra, rb):
            del r["wall_time"], r["cpu_time"], r["run_id"]      # timings and identity
        assert ra == rb


X_BAND_STRAINS = np.array([0.0, 0.02, 0.04, 0.06, 0.08, 0.11, 0.13])


def write_x_band_run(run_dir, axial_strain=X_BAND_STRAINS):
    """A finished-looking synthetic run folder: an X of 7 d bands at 56 deg slipping to 0.3 w.

    3000 pentagons (``synthetic.pentagon_packing(3000, seed=8)``), one frame per
    ``axial_strain``; the outline follows the same field. No status.json is written.
    """
    from dembench.frame import Frame
    from dembench.measure import synthetic as sy

    shapes, X, A = sy.pentagon_packing(3000, seed=8)
    d = shapes.mean_diameter
    c, width = X.mean(axis=0), 7.0 * d
    ol0 = sy.particle_outline(shapes, X, A, 0.5 * d)
    frames = []
    for k, s in enumerate(np.linspace(0.0, 0.3, len(axial_strain)) * width):
        u, rot = sy.conjugate_x(X, c, np.radians(56.0), width, s)
        uo, _ = sy.conjugate_x(ol0, c, np.radians(56.0), width, s)
        frames.append(Frame(time=float(k), positions=X + u, angles=A + rot, boundary=ol0 + uo))
    sy.write_run(run_dir, shapes, frames, axial_strain=axial_strain)
    return run_dir
