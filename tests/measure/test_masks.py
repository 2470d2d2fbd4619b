import numpy as np
import pytest
import shapely

from dembench.measure import BandDetector, Mask, MeasureError, points_in_polygon, shear_strain_field
from dembench.measure import synthetic as sy


def test_points_in_polygon_matches_shapely():
    rng = np.random.default_rng(4)
    k = 9
    ang = np.sort(rng.uniform(0, 2 * np.pi, k))
    rad = rng.uniform(0.3, 1.0, k)
    poly = np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])  # star-shaped, non-convex
    pts = rng.uniform(-1, 1, (4000, 2))
    ref = shapely.contains_xy(shapely.Polygon(poly), pts[:, 0], pts[:, 1])
    np.testing.assert_array_equal(points_in_polygon(pts, poly), ref)
    np.testing.assert_array_equal(points_in_polygon(pts, poly[::-1]), ref)


def test_mask_vertices_follow_their_particles(packing):
    shapes, X, _ = packing
    d = shapes.mean_diameter
    c = X.mean(axis=0)
    square = c + 6 * d * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]])
    m = Mask.from_polygon(square, X, name="sq")
    # snapped to the nearest particles, and attached to them
    nearest = np.argmin(np.hypot(*(X[None] - square[:, None]).transpose(2, 0, 1)), axis=1)
    np.testing.assert_array_equal(m.vertices(X), X[nearest])
    assert np.max(np.hypot(*(m.vertices(X) - square).T)) < 0.8 * d
    rng = np.random.default_rng(0)
    x = X @ np.array([[1.2, 0.3], [0.0, 0.85]]).T + rng.normal(scale=0.1 * d, size=X.shape)
    np.testing.assert_array_equal(m.vertices(x), x[nearest])
    # the mask deforms with the specimen: area follows det F up to the jitter
    assert m.area(x) / m.area(X) == pytest.approx(1.2 * 0.85, rel=2.1e-3)   # 7e-4, margin 3x
    assert m.area(X) == pytest.approx(shapely.Polygon(m.vertices(X)).area, rel=1e-12)
    inside = m.contains(x, x)
    assert inside.sum() == pytest.approx(m.contains(X, X).sum(), rel=0.1)


def test_mask_from_band_covers_the_centre_portion(band_case):
    c = band_case
    x = c["X"] + sy.band_displacement(c["X"], c["centre"], c["angle"], c["width"], c["width"])
    strain = shear_strain_field(c["X"], x).shear_strain.values
    band = BandDetector(max_bands=1).compute(x, strain).isel(band=0)
    m = Mask.from_band(band, x, length_fraction=0.5, width_fraction=0.6)
    assert m.name == "band0"
    t = np.array([np.cos(c["angle"]), np.sin(c["angle"])])
    v = m.vertices(x)
    s = (v - c["centre"]) @ np.array([-t[1], t[0]])
    # within the requested 0.6 of the band width, up to the snap to the nearest
    # particle: measured 0.47 d beyond it, at most the covering radius of the jittered
    # lattice (1.18 d / sqrt(3) + jitter = 0.75 d)
    assert np.all(np.abs(s) < 0.3 * c["width"] + 0.75 * c["d"])
    u = (v - band.centre.values) @ t
    # measured 2.5 % and 0.15 deg, margins 3x
    assert np.ptp(u) == pytest.approx(0.5 * float(band.length), rel=0.075)
    assert abs(np.degrees(m.direction(x)) - 55.0) < 0.45
    assert m.is_simple(x)


def test_mask_errors(packing):
    _, X, _ = packing
    tiny = X[0] + 1e-6 * np.array([[0, 0], [1, 0], [0, 1]])
    with pytest.raises(MeasureError, match="polygon"):
        Mask.from_polygon(tiny, X)
    with pytest.raises(MeasureError, match="particle_ids"):
        Mask(np.array([1, 2]), np.array([1, 2]))
    with pytest.raises(MeasureError, match="axis_ids"):
        Mask(np.array([1, 2, 3]), np.array([4, 4]))
    m = Mask(np.array([1, 2, 3]), np.array([1, 3]))
    with pytest.raises(MeasureError, match="positions"):
        m.vertices(X[:2])
