"""experiments/biaxial.py on the real dembench.loading.BiaxialTest: outputs, kill and resume.

The specimen is a small lattice saved as a Specimen file (no pluviation, to stay fast).
"""

import numpy as np
import pytest

import biaxial
from _config import BiaxialConfig
import dembench.specimen as specimen_mod
from dembench.io import open_series, open_trajectory, read_frame


@pytest.fixture(scope="module")
def specimen_file(tmp_path_factory):
    from dembench.packing import lattice_box

    particles, walls = lattice_box(24, 1e-3, spacing=1.0, width=4, seed=2, aspect_ratio=1.4,
                                   size_spread=0.2)
    box = np.array([walls[3].point[0], walls[0].point[1], walls[1].point[0], walls[2].point[1]])
    sp = specimen_mod.Specimen(particles.shapes, particles.shape_index, particles.positions,
                               particles.angles, particles.density, box,
                               {"normal_stiffness": 1e8})
    path = tmp_path_factory.mktemp("specimen") / "specimen.nc"
    sp.save(path)
    return path


def _cfg(path):
    cfg = BiaxialConfig()
    cfg.specimen.path = str(path)
    cfg.material.normal_stiffness = 1e8
    cfg.loading.axial_strain_rate = 20.0
    cfg.loading.final_axial_strain = 0.004
    cfg.output.n_frames = 5
    cfg.output.checkpoint_every = 2
    cfg.output.progress = False
    return cfg


def test_real_biaxial_killed_and_resumed_equals_unbroken(specimen_file, tmp_path):
    ref = tmp_path / "unbroken"
    s_ref = biaxial.run_experiment(_cfg(specimen_file), ref)
    for name in ("trajectory.nc", "global.nc", "run.rrd", "biaxial.png", "checkpoint.npz",
                 "specimen.nc", "config.yaml"):
        assert (ref / name).exists(), name
    out = tmp_path / "killed"
    with pytest.raises(biaxial._Kill):
        biaxial.run_experiment(_cfg(specimen_file), out, kill_after_frames=3)
    s = biaxial.run_experiment(BiaxialConfig(resume=str(out)), tmp_path / "unused")
    assert s["peak_stress_ratio"] == s_ref["peak_stress_ratio"]
    with open_series(out / "global.nc") as a, open_series(ref / "global.nc") as b:
        assert a.sizes["frame"] == 6
        for name in b.data_vars:
            np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    with open_trajectory(out / "trajectory.nc") as a, open_trajectory(ref / "trajectory.nc") as b:
        fa, fb = read_frame(a, -1), read_frame(b, -1)
        for key in fb:
            np.testing.assert_array_equal(fa[key], fb[key], err_msg=key)
