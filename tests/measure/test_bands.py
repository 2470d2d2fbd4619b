import numpy as np
import pytest

from dembench.measure import (BandDetector, decompose, delaunay_triangles, inclination_estimates,
                              max_shear_segments, otsu_threshold, painted_grid, particle_rotation,
                              rotation_history, shear_strain_field, velocity_gradient)
from dembench.measure import synthetic as sy


def angle_diff(a, b):
    return abs((a - b + 90.0) % 180.0 - 90.0)


def test_detects_single_band_from_strain_and_rotation(band_case):
    c = band_case
    frames = sy.shear_band_frames(c["X"], c["A"], c["centre"], c["angle"], c["width"],
                                  np.linspace(0.0, 1.0, 3), c["mean_rate"])
    last = frames[-1]
    strain = shear_strain_field(c["X"], last.positions).shear_strain.values
    rotation = np.abs(particle_rotation(last.angles, frames[0].angles).values)
    # measured (strain, rotation): direction 0.28, 0.05 deg (bound: the 0.4 deg of
    # docs/local-measures.md); width 0.9 %, 0.4 % and centreline offset 0.05 d,
    # 0.01 d (margins 3x)
    for field in (strain, rotation):
        res = BandDetector(max_bands=2).compute(last.positions, field)
        assert res.sizes["band"] == 1  # the second Hough peak is noise and is refused
        assert angle_diff(float(res.direction[0]), 55.0) < 0.4
        assert abs(float(res.width[0]) / c["width"] - 1.0) < 0.03
        # the centreline passes through the prescribed centre
        t = np.array([np.cos(c["angle"]), np.sin(c["angle"])])
        off = (res.centre.values[0] - c["centre"]) @ np.array([-t[1], t[0]])
        assert abs(off) < 0.15 * c["d"]
        assert res.inclination.attrs["units"] == "degree"


@pytest.mark.parametrize("direction", [45.0, 90.0, 120.0])
@pytest.mark.parametrize("gamma, noise, max_angle_error, max_width_error", [
    (1.0, 0.0, 0.4, 0.05),      # measured 0.15 deg, 4.8 %; bounds: the docs' claim
    (0.5, 0.05, 0.4, 0.06),     # measured 0.13 deg, 2.1 % (margins 3x)
    (0.1, 0.03, 3.2, 0.22),     # measured 1.05 deg, 7.5 % (margins 3x)
])
def test_band_direction_and_width_at_the_documented_accuracy(band_case, direction, gamma, noise,
                                                            max_angle_error, max_width_error):
    """docs/local-measures.md: single bands at 45-120 deg, with and without position noise."""
    c = band_case
    angle = np.radians(direction)
    frames = sy.shear_band_frames(c["X"], c["A"], c["centre"], angle, c["width"],
                                  np.array([0.0, 1.0]), gamma * c["width"])
    x = frames[-1].positions + np.random.default_rng(7).normal(scale=noise * c["d"],
                                                               size=c["X"].shape)
    fields = [shear_strain_field(c["X"], x).shear_strain.values]
    if not noise:
        fields.append(np.abs(particle_rotation(frames[-1].angles, frames[0].angles).values))
    for field in fields:
        res = BandDetector(max_bands=2).compute(x, field)
        assert res.sizes["band"] == 1
        assert angle_diff(float(res.direction[0]), direction) < max_angle_error
        assert abs(float(res.width[0]) / c["width"] - 1.0) < max_width_error


@pytest.fixture(scope="module")
def x_packing():
    return sy.pentagon_packing(3000, seed=5)


@pytest.mark.parametrize("gamma, noise, max_angle_error, max_width_error", [
    (1.2, 0.0, 0.26, 0.033),    # measured 0.086 deg, 1.1 % (margins 3x)
    (0.5, 0.05, 0.4, 0.066),    # measured 0.13 deg, 2.2 %
    (0.1, 0.03, 0.66, 0.21),    # measured 0.22 deg, 7.0 %
])
def test_detects_x_pattern_on_reference_configuration(x_packing, gamma, noise, max_angle_error,
                                                      max_width_error):
    shapes, X, _ = x_packing
    d = shapes.mean_diameter
    width = 7.0 * d
    x = X + sy.x_band_displacement(X, X.mean(axis=0), np.radians(57.0), width, gamma * width)
    x += np.random.default_rng(7).normal(scale=noise * d, size=x.shape)
    strain = shear_strain_field(X, x).shear_strain.values
    res = BandDetector(max_bands=2, friction_angle=30.0, dilatancy_angle=12.0).compute(X, strain)
    assert res.sizes["band"] == 2
    got = sorted(res.direction.values)
    assert angle_diff(got[0], 57.0) < max_angle_error
    assert angle_diff(got[1], 123.0) < max_angle_error
    np.testing.assert_allclose(res.inclination.values, 57.0, atol=max_angle_error)
    assert np.all(np.abs(res.width.values / width - 1.0) < max_width_error)
    assert float(res.mohr_coulomb) == 60.0 and float(res.roscoe) == 51.0
    assert float(res.arthur) == pytest.approx(45.0 + 42.0 / 4)


def test_inclination_estimates():
    est = inclination_estimates(36.0, 8.0)
    assert float(est.mohr_coulomb) == pytest.approx(63.0)
    assert float(est.roscoe) == pytest.approx(49.0)
    assert float(est.arthur) == pytest.approx(56.0)


def test_otsu_separates_two_modes():
    rng = np.random.default_rng(2)
    v = np.concatenate([rng.normal(0.1, 0.03, 5000), rng.normal(1.0, 0.1, 800)])
    thr = otsu_threshold(v)
    assert np.mean(v[:5000] > thr) < 0.01 and np.mean(v[5000:] < thr) < 0.01


def test_otsu_matches_a_naive_reference_on_overlapping_modes():
    """Reference: Otsu on the sorted samples themselves (every split), no histogram."""
    rng = np.random.default_rng(2)
    v = np.concatenate([rng.normal(0.0, 1.0, 5000), rng.normal(3.0, 0.7, 2000)])
    s = np.sort(v)
    k = np.arange(1, s.size)
    c = np.cumsum(s)
    between = k * (s.size - k) * (c[:-1] / k - (c[-1] - c[:-1]) / (s.size - k)) ** 2
    i = int(np.argmax(between))
    ref = 0.5 * (s[i] + s[i + 1])
    # the histogram quantises the cut: measured 0.17 of a bin (256 bins), margin 3x
    assert abs(otsu_threshold(v) - ref) < 0.5 * np.ptp(v) / 256


def test_painted_grid_follows_affine_deformation(packing):
    _, X, _ = packing
    F = np.array([[1.1, 0.4], [-0.05, 0.9]])
    x = X @ F.T + np.array([1e-3, 2e-3])
    g = painted_grid(X, x, spacing=5e-3, samples_per_cell=3)
    ref, pos = g.h_reference.values, g.h_position.values
    ok = np.isfinite(pos[..., 0])
    assert ok.mean() > 0.8
    np.testing.assert_allclose(pos[ok], ref[ok] @ F.T + np.array([1e-3, 2e-3]), atol=1e-15)
    assert g.v_position.dims == ("vline", "vsample", "xy")
    # outside the specimen the grid is not painted
    g2 = painted_grid(X, x, spacing=5e-3, bounds=(X[:, 0].min() - 0.05, 0, X[:, 0].max(), 0.01))
    assert np.isnan(g2.h_position.values[:, 0, 0]).all()


def test_painted_grid_kinks_across_a_band(band_case):
    c = band_case
    x = c["X"] + sy.band_displacement(c["X"], c["centre"], c["angle"], c["width"], c["width"])
    g = painted_grid(c["X"], x, spacing=4 * c["d"])
    disp = g.h_position.values - g.h_reference.values
    t = np.array([np.cos(c["angle"]), np.sin(c["angle"])])
    s = (g.h_reference.values - c["centre"]) @ np.array([-t[1], t[0]])
    far = np.isfinite(disp[..., 0]) & (np.abs(s) > c["width"])
    # rigid blocks either side of the band are offset by +-slip/2 along the band
    along = disp[far] @ t
    np.testing.assert_allclose(np.abs(along), 0.5 * c["width"], rtol=1e-9)


def test_max_shear_segments_point_along_the_band(band_case):
    c = band_case
    v = sy.band_profile(c["X"], c["centre"], c["angle"], c["width"])[:, None] * c["width"] * \
        np.array([np.cos(c["angle"]), np.sin(c["angle"])])
    tri = delaunay_triangles(c["X"]).triangles
    L = velocity_gradient(c["X"], v, tri)
    seg = max_shear_segments(c["X"], L, tri, scale=1e-3)
    t = np.array([np.cos(c["angle"]), np.sin(c["angle"])])
    s = (seg.center.values - c["centre"]) @ np.array([-t[1], t[0]])
    inside = np.abs(s) < 0.5 * c["width"] - 1.5 * c["d"]
    assert inside.sum() > 100
    assert np.all(seg.magnitude.values[np.abs(s) > 0.5 * c["width"] + 1.5 * c["d"]] < 1e-9)
    np.testing.assert_allclose(seg.magnitude.values[inside], 1.0, rtol=1e-9)
    np.testing.assert_allclose(np.degrees(seg.angle.values[inside]) % 180.0, 55.0, atol=1e-6)
    length = np.hypot(*(seg.end.values - seg.start.values).T)
    np.testing.assert_allclose(length, 1e-3 * seg.magnitude.values, rtol=1e-9)
    assert decompose(L).slip_angle.attrs["units"] == "rad"


def test_rotation_history_unwraps():
    t = np.linspace(0.0, 1.0, 40)
    true = 9.0 * t[:, None] * np.array([1.0, -0.5])[None]
    wrapped = (true + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(rotation_history(wrapped).values, true, atol=1e-12)
