import numpy as np
import pytest
import shapely.geometry as sg
from hypothesis import given, settings, strategies as st

from dembench.geometry import (GeometryError, ShapeTable, pentagon, polar_second_moment,
                               polygon_centroid, regular_polygon, signed_area, validate_polygon,
                               world_vertices)


def test_square_mass_properties():
    a = 2.0
    sq = np.array([[0, 0], [a, 0], [a, a], [0, a]], float)
    assert signed_area(sq) == pytest.approx(a * a)
    np.testing.assert_allclose(polygon_centroid(sq), [1.0, 1.0])
    # about the centroid: integral |x|^2 dA = a^4 / 6
    assert polar_second_moment(sq - 1.0) == pytest.approx(a ** 4 / 6.0)


def test_regular_polygon_moment_matches_formula():
    # polar moment of a regular n-gon of circumradius R: A R^2 (1 + 2 cos^2(pi/n)) / 6
    for n in range(3, 13):
        v = regular_polygon(n, 1.3)
        area = signed_area(v)
        expected = area * 1.3 ** 2 * (1 + 2 * np.cos(np.pi / n) ** 2) / 6
        assert polar_second_moment(v) == pytest.approx(expected, rel=1e-12)


def test_pentagon_size_and_aspect():
    p = pentagon(0.02, aspect_ratio=1.4)
    ref = sg.Polygon(p)                     # areas and centroids by shapely, not by geometry.py
    assert np.sqrt(4 * ref.area / np.pi) == pytest.approx(0.02, rel=1e-12)
    np.testing.assert_allclose(ref.centroid.coords[0], 0.0, atol=1e-15)
    assert np.ptp(p[:, 0]) > np.ptp(p[:, 1])


@pytest.mark.parametrize("bad, match", [
    ([[0, 0], [1, 0]], "allowed range is 3..12"),
    (regular_polygon(13), "allowed range is 3..12"),
    ([[0, 0], [1, 0], [2, 0]], "zero area"),
    ([[0, 0], [2, 0], [1, 0.2], [1, 2]], "not strictly convex"),
    ([[0, 0], [1, 0], [0, 1], [1, 1]], "convex|self-intersecting"),
    ([[0, 0], [1, 0], [1, 0], [0, 1]], "coincide"),
    ([[0, 0], [1, np.nan], [0, 1]], "finite"),
])
def test_invalid_vertex_tables_are_rejected(bad, match):
    with pytest.raises(GeometryError, match=match):
        validate_polygon(bad)


def test_pentagram_is_self_intersecting():
    star = regular_polygon(5)[[0, 2, 4, 1, 3]]
    with pytest.raises(GeometryError, match="self-intersecting|convex"):
        validate_polygon(star)


def test_clockwise_is_reversed_or_rejected():
    cw = regular_polygon(5)[::-1]
    v = validate_polygon(cw)
    assert signed_area(v) > 0
    with pytest.raises(GeometryError, match="clockwise"):
        validate_polygon(cw, fix_orientation=False)


@settings(max_examples=50, deadline=None)
@given(st.integers(3, 12), st.floats(0.1, 10.0), st.floats(-np.pi, np.pi),
       st.floats(-5, 5), st.floats(-5, 5))
def test_world_vertices_is_a_rigid_motion(n, r, angle, x, y):
    table = ShapeTable.from_polygons([regular_polygon(n, r)])
    w = world_vertices(table.local_vertices, table.n_vertices, np.array([0]),
                       np.array([[x, y]]), np.array([angle]))[0, :n]
    assert signed_area(w) == pytest.approx(table.area[0], rel=1e-12)
    np.testing.assert_allclose(polygon_centroid(w), [x, y], atol=1e-12 * (1 + abs(x) + abs(y)))
