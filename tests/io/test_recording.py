"""The rerun recording and the biaxial figure are written and can be read back."""

import numpy as np

from dembench.measure.global_measures import Reference, global_measures
from dembench.viz.biaxial_figure import biaxial_figure
from dembench.viz.recording import Recording, closed_strips, read_recording, rotation_colors


def test_recording_reads_back_every_kth_frame(tmp_path, standin_frames):
    static, frames = standin_frames
    ref = Reference.from_frame(frames[0], static)
    path = tmp_path / "run.rrd"
    with Recording(path, static, every=2, recording_id="test") as rec:
        logged = [rec.log(k, f, global_measures(f, static, ref)) for k, f in enumerate(frames)]
    assert logged == [True, False, True, False]
    got = read_recording(path)
    steps = [frames[0].step, frames[2].step]
    for entity in ("/specimen/particles", "/specimen/boundary", "/series/stress_ratio",
                   "/series/volumetric_strain", "/series/axial_strain"):
        assert got[entity]["steps"] == steps, entity


def test_strips_are_closed_and_colours_centred():
    lv = np.zeros((2, 5, 2))
    lv[0, :3] = [[0, 0], [1, 0], [0, 1]]
    lv[1, :4] = [[0, 0], [1, 0], [1, 1], [0, 1]]
    strips = closed_strips(lv, np.array([3, 4]), np.array([0, 1, 1]), np.zeros((3, 2)), np.zeros(3))
    assert [s.shape for s in strips] == [(4, 2), (5, 2), (5, 2)]
    assert all(np.array_equal(s[0], s[-1]) for s in strips)
    c = rotation_colors(np.array([-1.0, 0.0, 1.0, 5.0]), 1.0)
    assert c.dtype == np.uint8 and c.shape == (4, 3)
    assert c[0, 2] > c[0, 0] and c[2, 0] > c[2, 2] and np.array_equal(c[2], c[3])


def test_biaxial_figure_is_a_png(tmp_path, standin_frames):
    static, frames = standin_frames
    ref = Reference.from_frame(frames[0], static)
    rows = [global_measures(f, static, ref) for f in frames]
    series = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    out = biaxial_figure(series, frames[-1], static, tmp_path / "biaxial.png", title="test")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob("*.tmp*"))
