import numpy as np
import pytest

from dembench.measure import (MeasureError, delaunay_triangles, filter_triangles, sized_triangles,
                              triangle_geometry)


def test_geometry_of_known_triangles():
    x = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, np.sqrt(3) / 2], [0.0, 1.0], [3.0, 0.0]])
    tri = np.array([[0, 1, 2], [0, 2, 1], [0, 1, 3]])
    g = triangle_geometry(x, tri)
    np.testing.assert_allclose(g.area.values, [np.sqrt(3) / 4, -np.sqrt(3) / 4, 0.5])
    np.testing.assert_allclose(g.min_angle.values, [60.0, 60.0, 45.0])
    np.testing.assert_allclose(g.condition.values[:2], 1.0, rtol=1e-12)
    # reference: condition number from numpy's SVD of E W^-1
    W = np.array([[1.0, 0.5], [0.0, np.sqrt(3) / 2]])
    E = np.column_stack([x[1] - x[0], x[3] - x[0]])
    s = np.linalg.svd(E @ np.linalg.inv(W), compute_uv=False)
    np.testing.assert_allclose(g.condition.values[2], s[0] / s[1], rtol=1e-12)
    np.testing.assert_allclose(g.centroid.values[2], [1.0 / 3, 1.0 / 3])


def test_filter_counts_each_rejection_and_orients_ccw():
    a = np.radians(5.0)
    x = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.8], [2.0, 0.0],
                  [np.cos(a), np.sin(a)], [0.0, 1.0]])
    tri = np.array([[0, 1, 2],   # good
                    [0, 2, 1],   # good, clockwise
                    [0, 1, 3],   # collinear -> degenerate
                    [0, 0, 2],   # repeated particle -> degenerate
                    [0, 1, 4],   # 5 degree sliver -> min_angle
                    [0, 1, 5]])  # right isosceles: min angle 45, condition sqrt(3)
    ts = filter_triangles(x, tri, min_angle=10.0, max_condition=1.6)
    assert ts.rejected == {"degenerate": 2, "min_angle": 1, "condition": 1}
    assert len(ts) == 2 and ts.n_rejected == 4
    g = triangle_geometry(x, ts.triangles)
    assert np.all(g.area.values > 0)
    ts2 = filter_triangles(x, tri, min_angle=4.0)
    assert ts2.rejected["min_angle"] == 0 and len(ts2) == 4


def test_delaunay_triangles_cover_specimen(packing):
    shapes, x, _ = packing
    ts = delaunay_triangles(x, min_angle=15.0)
    g = triangle_geometry(x, ts.triangles)
    assert np.all(g.area.values > 0)
    assert g.min_angle.values.min() >= 15.0
    assert 1.7 * len(x) < len(ts) + ts.n_rejected < 2.0 * len(x)
    # a lattice-like packing has almost no slender Delaunay triangles except at the hull
    assert ts.n_rejected < 0.05 * (len(ts) + ts.n_rejected)


@pytest.mark.parametrize("size", [1.5, 3.0, 5.0])
def test_sized_triangles_have_the_requested_size(packing, size):
    shapes, x, _ = packing
    d = shapes.mean_diameter
    ts = sized_triangles(x, size=size, particle_diameter=d, per_particle=2)
    tri = ts.triangles
    edges = np.concatenate([np.hypot(*(x[tri[:, i]] - x[tri[:, (i + 1) % 3]]).T) for i in range(3)])
    # corners snap to particles, so the size is met to within half a particle spacing
    assert abs(np.median(edges) - size * d) < max(0.15 * size * d, 0.55 * d)
    g = triangle_geometry(x, tri)
    assert np.all(g.area.values > 0) and g.min_angle.values.min() >= 15.0
    # triangles reaching past the free boundary are rejected and counted
    assert ts.rejected["snap_distance"] > 0
    assert ts.n_candidates == 2 * len(x)
    assert len(ts) + ts.n_rejected == ts.n_candidates
    # overlap: more triangles than a partition of the same size would need
    total = np.abs(g.area.values).sum()
    hull_area = np.ptp(x[:, 0]) * np.ptp(x[:, 1])
    assert total > 0.5 * hull_area * min(size, 2.0)


def test_sized_triangles_validate():
    x = np.random.default_rng(0).uniform(size=(20, 2))
    with pytest.raises(MeasureError, match="size"):
        sized_triangles(x, size=0.0, particle_diameter=0.1)
    with pytest.raises(MeasureError, match="per_particle"):
        sized_triangles(x, size=2.0, particle_diameter=0.1, per_particle=9)
