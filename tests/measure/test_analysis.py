"""The run analysis (dembench.measure.analysis) on synthetic runs with known answers."""

import json

import numpy as np
import pytest
import shapely

import dembench
from dembench.measure import BandDetector, shear_strain_field
from dembench.measure import synthetic as sy
from dembench.measure.analysis import RunAnalysis, analyse_run
from dembench.frame import Frame
from dembench.measure.trajectory import make_trajectory
from references import particle_polygons, shapely_void_ratios


def angle_diff(a, b):
    return np.abs((np.asarray(a) - b + 90.0) % 180.0 - 90.0)


@pytest.fixture(scope="module")
def sheared_band_run(tmp_path_factory):
    """A looser band (every 3rd particle removed) at 55 deg, 8 d wide, sheared to gamma = 0.5.

    The particles in the band turn by -gamma/2 (the continuum spin of simple shear), the
    others by a small random amount; the outline is carried by the same displacement.
    """
    shapes, X, A = sy.pentagon_packing(2500, seed=11)
    d = shapes.mean_diameter
    centre, angle, width = X.mean(axis=0) + np.array([0.7, -1.3]) * d, np.radians(55.0), 8.0 * d
    in_band = np.abs(sy.band_profile(X, centre, angle, width)) < 0.5
    keep = ~(in_band & (np.arange(len(X)) % 3 == 0))
    sh = sy.Shapes(shapes.shape_index[keep], shapes.local_vertices, shapes.n_vertices, shapes.shape_area)
    X, A = X[keep], A[keep]
    ol0 = sy.particle_outline(sh, X, A, 0.5 * d)
    rng = np.random.default_rng(2)
    noise = rng.normal(0.0, 0.005, len(X))
    frames, gammas = [], np.linspace(0.0, 0.5, 11)
    for k, g in enumerate(gammas):
        slip = g * width
        rot = sy.band_rotation(X, centre, angle, width, slip) + noise * (k > 0)
        frames.append(Frame(time=float(k), positions=X + sy.band_displacement(X, centre, angle, width, slip),
                            angles=A + rot,
                            boundary=ol0 + sy.band_displacement(ol0, centre, angle, width, slip)))
    path = sy.write_run(tmp_path_factory.mktemp("run") / "band", sh, frames,
                        axial_strain=np.linspace(0.0, 0.05, len(frames)))
    return dict(path=path, shapes=sh, frames=frames, d=d, angle=55.0, width=width, gammas=gammas)


def test_analysis_recovers_the_prescribed_band(sheared_band_run):
    c = sheared_band_run
    status = analyse_run(c["path"], progress=False, figure=False, recording=False, exact_every=5)
    assert status["outputs"] == ["local.nc"] and not status["notes"]
    with dembench.open_run(c["path"]) as run:
        loc = run["local"].to_dataset()
        assert list(loc.band.values) == ["A"]
        formed = loc.band_formed.values[:, 0] == 1
        assert formed[1:].all()
        # direction within 1 deg (0.6 measured: a third of the band's particles are missing
        # and the weakest frame has rotation/noise = 5) and width within 5 %
        assert np.all(angle_diff(loc.band_direction_deg.values[formed, 0], c["angle"]) < 1.0)
        np.testing.assert_allclose(loc.band_width.values[formed, 0], c["width"], rtol=0.05)
        np.testing.assert_allclose(loc.band_width_d.values[formed, 0] * loc.mean_diameter,
                                   loc.band_width.values[formed, 0], rtol=1e-12)
        # accumulated shear: the prescribed gamma; the mask axis is along the band: sign +
        np.testing.assert_allclose(loc.band_gamma.values[:, 0], c["gammas"], atol=0.01 * c["gammas"][-1])
        np.testing.assert_allclose(loc.gamma_s.values, c["gammas"], atol=0.01 * c["gammas"][-1])
        # the axial strain coordinate comes from global.nc
        np.testing.assert_allclose(loc.axial_strain.values, np.linspace(0.0, 0.05, 11))
        assert loc.e_s.coords["axial_strain"].attrs["units"] == "1"
        # band and remainder against shapely on the same particles and the stored masks
        for k in (0, 10):
            fr = c["frames"][k]
            polys = [p[np.all(np.isfinite(p), axis=1)] for p in loc.mask_vertices.values[k]]
            sh = c["shapes"]
            particles = particle_polygons(sh.local_vertices, sh.n_vertices, sh.shape_index,
                                          fr.positions, fr.angles)
            e, es, er = shapely_void_ratios(particles, fr.boundary, polys)
            assert abs(float(loc.e[k]) - e) < 3.5e-3
            assert abs(float(loc.e_s[k]) - es) < 3.5e-3
            assert abs(float(loc.e_r[k]) - er) < 3.5e-3
            assert float(loc.e_s_exact[k]) == pytest.approx(es, rel=1e-9)
        # the band is looser by construction: 1/3 of its particles are missing
        assert float(loc.e_s[0] - loc.e_r[0]) > 0.4
        # every variable carries CF units and a long name
        for name, v in loc.variables.items():
            if name not in loc.dims:
                assert "units" in v.attrs and "long_name" in v.attrs, name
        for name in ("frame", "axial_strain", "band", "mask"):
            assert name in loc.coords


def test_analyse_run_is_idempotent_and_writes_atomically(sheared_band_run, tmp_path):
    import shutil

    run = tmp_path / "copy"
    shutil.copytree(sheared_band_run["path"], run)
    first = analyse_run(run, progress=False, figure=True, recording=True, record_every=4)
    assert sorted(first["outputs"]) == ["biaxial.png", "local.nc", "run.rrd"]
    stamp = {p.name: p.stat().st_mtime_ns for p in run.iterdir()}
    again = analyse_run(run, progress=False, figure=True, recording=True, record_every=4)
    assert again["skipped"] and {p.name: p.stat().st_mtime_ns for p in run.iterdir()} == stamp
    # other options redo it
    other = analyse_run(run, progress=False, figure=False, recording=False, record_every=4,
                        exact_every=0)
    assert not other.get("skipped") and json.loads((run / "analysis.json").read_text())["options"][
        "exact_every"] == 0
    assert not list(run.glob("*.tmp*"))
    assert (run / "biaxial.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_recording_holds_every_view_for_every_kth_frame(sheared_band_run, tmp_path):
    import shutil

    from dembench.viz.recording import read_recording

    run = tmp_path / "rec"
    shutil.copytree(sheared_band_run["path"], run)
    analyse_run(run, progress=False, figure=False, recording=True, record_every=3)
    got = read_recording(run / "run.rrd")
    steps = [0, 3, 6, 9, 10]     # every 3rd frame and the last (step = frame index here)
    for entity in ("particles", "boundary", "grid", "bands", "masks"):
        assert got[f"/specimen/{entity}"]["steps"] == steps, entity
    assert got["/specimen/max_shear"]["steps"] == steps[1:]     # a rate needs an interval
    for s in ("axial_strain", "void_ratio/global", "void_ratio/band", "shear_strain/band"):
        assert got[f"/series/{s}"]["steps"] == steps, s
    assert "/series/stress_ratio" not in got     # a synthetic run has no stress


def test_rotation_and_strain_detection_agree_on_a_synthetic_x():
    shapes, X, A = sy.pentagon_packing(3000, seed=8)
    d = shapes.mean_diameter
    c = X.mean(axis=0)
    width = 7.0 * d
    u, rot = sy.conjugate_x(X, c, np.radians(56.0), width, 0.3 * width)
    x = X + u
    strain = shear_strain_field(X, x).shear_strain.values
    got = {}
    for where, points in (("current", x), ("reference", X)):
        for name, field in (("rotation", np.abs(rot)), ("strain", strain)):
            res = BandDetector(max_bands=2).compute(points, field)
            assert res.sizes["band"] == 2, (where, name)
            order = np.argsort(res.direction.values)
            got[where, name] = (res.direction.values[order], res.width.values[order])
    for where in ("current", "reference"):
        # the two fields give the same bands: 0.5 deg, 10 % in width
        r, s = got[where, "rotation"], got[where, "strain"]
        np.testing.assert_array_less(angle_diff(r[0], s[0]), 0.5)
        np.testing.assert_allclose(r[1], s[1], rtol=0.1)
    # on the reference configuration both find the prescribed X (0.4 deg, 5 %, as documented);
    # on the current one each band's slip has offset the other's arms by 0.15 w (~3 deg here)
    for name in ("rotation", "strain"):
        direction, w = got["reference", name]
        np.testing.assert_array_less(angle_diff(direction, np.array([56.0, 124.0])), 0.4)
        np.testing.assert_allclose(w, width, rtol=0.05)


def test_x_gives_two_arm_masks_per_band_and_their_shear():
    """An X: two bands tracked, four arm masks off the crossing, each arm's gamma recovered."""
    shapes, X, A = sy.pentagon_packing(3000, seed=8)
    d = shapes.mean_diameter
    c, width = X.mean(axis=0), 7.0 * d
    ol0 = sy.particle_outline(shapes, X, A, 0.5 * d)
    slips = np.linspace(0.0, 0.3, 7) * width
    frames = []
    for k, s in enumerate(slips):
        u, rot = sy.conjugate_x(X, c, np.radians(56.0), width, s)
        uo, _ = sy.conjugate_x(ol0, c, np.radians(56.0), width, s)
        frames.append(Frame(time=float(k), positions=X + u, angles=A + rot, boundary=ol0 + uo))
    loc = RunAnalysis(exact_every=0, fabric=False).compute(make_trajectory(shapes, frames))
    assert list(loc.band.values) == ["A", "B"] and list(loc.mask.values) == ["A1", "A2", "B1", "B2"]
    # A rises (56 deg), B falls (124 deg); under compression A shears with gamma < 0, B > 0.
    # In the current configuration each band's slip offsets the other's arms, which turns the
    # line through both arms by up to 3 deg at the last frame (0.15 w offset)
    assert angle_diff(loc.band_direction_deg.values[-1, 0], 56.0) < 3.5
    assert angle_diff(loc.band_direction_deg.values[-1, 1], 124.0) < 3.5
    assert angle_diff(loc.band_direction_deg.values[1, 0], 56.0) < 1.0
    want = slips[-1] / width
    np.testing.assert_allclose(loc.gamma.values[-1], [-want, -want, want, want], rtol=0.02)
    np.testing.assert_allclose(loc.band_gamma.values[-1], [-want, want], rtol=0.02)
    assert loc.gamma_s.values[-1] == pytest.approx(want, rel=0.02)
    # masks keep clear of the crossing and of each other
    polys = [shapely.Polygon(p[np.all(np.isfinite(p), axis=1)]) for p in loc.mask_vertices.values[-1]]
    assert all(not polys[i].intersects(polys[j]) for i in range(4) for j in range(i + 1, 4))
    assert not any(p.contains(shapely.Point(c)) for p in polys)
    assert np.all(loc.n_particles.values >= 30) and loc.n_particles_s.values[-1] >= 150
    # the strain field tracks the same bands: within 1 deg at every formed frame (0.6 measured)
    by_strain = RunAnalysis(field="strain", exact_every=0, fabric=False).compute(make_trajectory(shapes, frames))
    formed = (loc.band_formed.values == 1) & (by_strain.band_formed.values == 1)
    assert formed[-1].all()
    np.testing.assert_array_less(angle_diff(by_strain.band_direction_deg.values[formed],
                                            loc.band_direction_deg.values[formed]), 1.0)


def test_a_run_without_bands_gets_the_specimen_void_ratio_only():
    shapes, X, A = sy.pentagon_packing(400, seed=1)
    ol = sy.particle_outline(shapes, X, A, 0.5e-3)
    frames = [Frame(time=float(k), positions=X, angles=A, boundary=ol) for k in range(3)]
    with pytest.warns(UserWarning, match="no mask"):
        loc = RunAnalysis(exact_every=1).compute(make_trajectory(shapes, frames))
    assert loc.sizes.get("mask", 0) == 0 and "no mask" in loc.attrs["notes"]
    np.testing.assert_allclose(loc.e.values, loc.e_exact.values, atol=2e-3)


def test_run_analysis_validates():
    from dembench.measure import MeasureError

    with pytest.raises(MeasureError, match="field"):
        RunAnalysis(field="grid")
    with pytest.raises(MeasureError, match="max_bands"):
        RunAnalysis(max_bands=4)
    with pytest.raises(MeasureError, match="formed_contrast"):
        RunAnalysis(formed_contrast=0.5)
    shapes, X, A = sy.pentagon_packing(100, seed=1)
    no_outline = make_trajectory(shapes, [Frame(time=0.0, positions=X, angles=A)])
    with pytest.raises(MeasureError, match="outline"):
        RunAnalysis().compute(no_outline)
    with pytest.raises(FileNotFoundError, match="trajectory.nc"):
        analyse_run("/nonexistent/run")
