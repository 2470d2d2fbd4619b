import numpy as np
import pytest

from dembench.geometry import ShapeTable
from dembench.measure import MeasureError, exact_void_ratio, raster_void_ratio, void_partition


def overlap(a0, a1, b0, b1):
    return np.clip(np.minimum(a1, b1) - np.maximum(a0, b0), 0.0, None)


@pytest.fixture(scope="module")
def squares():
    """Unit-diameter-ish squares of side a on a grid of pitch p (no overlap)."""
    a, p = 0.8e-3, 1.0e-3
    table = ShapeTable.from_polygons([0.5 * a * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]])])
    i, j = np.meshgrid(np.arange(30), np.arange(20), indexing="ij")
    pos = np.column_stack([i.ravel() * p, j.ravel() * p])
    n = pos.shape[0]
    return dict(a=a, p=p, table=table, pos=pos, angles=np.zeros(n), si=np.zeros(n, dtype=np.int64))


def analytic_solid(sq, rect):
    x0, y0, x1, y1 = rect
    h = 0.5 * sq["a"]
    px, py = sq["pos"][:, 0], sq["pos"][:, 1]
    return float(np.sum(overlap(px - h, px + h, x0, x1) * overlap(py - h, py + h, y0, y1)))


def rect_poly(r):
    x0, y0, x1, y1 = r
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def args(sq):
    return sq["pos"], sq["angles"], sq["si"], sq["table"].local_vertices, sq["table"].n_vertices


def test_exact_void_ratio_is_analytic_for_squares(squares):
    sq = squares
    # a cell-aligned mask: e = (p^2 - a^2) / a^2 exactly
    aligned = (4.5e-3, 2.5e-3, 14.5e-3, 9.5e-3)
    res = exact_void_ratio(*args(sq), [rect_poly(aligned)])
    e_cell = (sq["p"] ** 2 - sq["a"] ** 2) / sq["a"] ** 2
    assert float(res.void_ratio[0]) == pytest.approx(e_cell, rel=1e-12)
    # a mask cutting through squares: solid area from 1-d interval overlaps
    cut = (3.17e-3, 1.93e-3, 17.61e-3, 12.29e-3)
    res = exact_void_ratio(*args(sq), [rect_poly(cut)])
    solid = analytic_solid(sq, cut)
    area = (cut[2] - cut[0]) * (cut[3] - cut[1])
    assert float(res.solid_area[0]) == pytest.approx(solid, rel=1e-12)
    assert float(res.void_ratio[0]) == pytest.approx((area - solid) / solid, rel=1e-11)
    assert res.void_ratio.attrs["units"] == "1"


def test_raster_void_ratio_converges_to_analytic(squares):
    sq = squares
    cut = (3.17e-3, 1.93e-3, 17.61e-3, 12.29e-3)
    solid = analytic_solid(sq, cut)
    area = (cut[2] - cut[0]) * (cut[3] - cut[1])
    e_true = (area - solid) / solid
    errs = []
    for ppd in (10.0, 20.0, 40.0, 80.0):
        r = raster_void_ratio(*args(sq), [rect_poly(cut)], pixels_per_diameter=ppd, particle_diameter=1e-3)
        errs.append(abs(float(r.void_ratio[0]) - e_true))
        assert int(r.solid_pixels[0]) > 0
    assert errs[-1] < 1e-4 * e_true             # measured 3.4e-5, margin 3x
    assert errs[-1] < errs[0]


def test_raster_agrees_with_exact_on_pentagons(packing):
    shapes, x, a = packing
    d = shapes.mean_diameter
    c = x.mean(axis=0)
    ang = np.radians(35.0)
    t, n = np.array([np.cos(ang), np.sin(ang)]), np.array([-np.sin(ang), np.cos(ang)])
    poly = np.array([c - 10 * d * t - 4 * d * n, c + 10 * d * t - 4 * d * n,
                     c + 10 * d * t + 4 * d * n, c - 10 * d * t + 4 * d * n, c - 13 * d * t])
    common = (x, a, shapes.shape_index, shapes.local_vertices, shapes.n_vertices, [poly])
    ex = exact_void_ratio(*common)
    ru = exact_void_ratio(*common, overlaps="union")
    # no three particles share a point: pairwise overlaps are exact (measured 1.8e-15)
    assert float(ex.void_ratio[0]) == pytest.approx(float(ru.void_ratio[0]), rel=1e-13)
    rs = raster_void_ratio(*common, pixels_per_diameter=36.0)
    # measured 4.2e-4, margin 3x (docs/local-measures.md: at most 6.8e-4 at 36 px/d)
    assert abs(float(rs.void_ratio[0]) - float(ex.void_ratio[0])) < 1.3e-3
    assert rs.attrs["pixels_per_particle"] == pytest.approx(np.pi / 4 * 36 ** 2)


def test_overlapping_particles_are_counted_once():
    table = ShapeTable.from_polygons([0.5e-3 * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]])])
    pos = np.array([[0.0, 0.0], [0.8e-3, 0.0]])  # overlap 0.2 mm x 1 mm
    common = (pos, np.zeros(2), np.zeros(2, dtype=np.int64), table.local_vertices, table.n_vertices)
    box = rect_poly((-2e-3, -2e-3, 2e-3, 2e-3))
    half = rect_poly((0.2e-3, -2e-3, 2e-3, 2e-3))  # cuts both squares and their overlap
    s_box = exact_void_ratio(*common, [box])
    assert float(s_box.solid_area[0]) == pytest.approx(1.8e-6, rel=1e-12)
    # clipped at x = 0.2 mm: square 1 keeps [0.2, 0.5], square 2 [0.3, 1.3]; union [0.2, 1.3]
    s_half = exact_void_ratio(*common, [half])
    assert float(s_half.solid_area[0]) == pytest.approx(1.1e-6, rel=1e-12)
    assert float(exact_void_ratio(*common, [box], overlaps="ignore").solid_area[0]) == pytest.approx(2e-6)
    r = raster_void_ratio(*common, [box], pixels_per_diameter=200, particle_diameter=1e-3)
    # the square edges fall on pixel edges, so the count is exact (measured 2e-16)
    assert float(r.solid_area[0]) == pytest.approx(1.8e-6, rel=1e-12)


@pytest.mark.parametrize("method", ["raster", "exact"])
def test_eq4_identity_is_exact(packing, method):
    shapes, x, a = packing
    d = shapes.mean_diameter
    lo, hi = x.min(axis=0), x.max(axis=0)
    spec = rect_poly((*lo, *hi))
    c = 0.5 * (lo + hi)
    band1 = np.array([c + [-12 * d, -20 * d], c + [-6 * d, -20 * d], c + [12 * d, 20 * d], c + [6 * d, 20 * d]])
    band2 = band1 * np.array([-1.0, 1.0]) + np.array([2 * c[0], 0.0])  # mirror: an X
    common = (x, a, shapes.shape_index, shapes.local_vertices, shapes.n_vertices)
    part = void_partition(*common, [band1, band2], spec, method=method, pixels_per_diameter=30)
    alpha, e, es, er = (float(part[k]) for k in ("alpha", "e", "e_s", "e_r"))
    assert 0.0 < alpha < 1.0
    assert abs(e - (alpha * es + (1 - alpha) * er)) < 1e-12
    assert abs(float(part.identity_residual)) < 1e-12
    # the global e is the void ratio of the specimen polygon alone
    fn = raster_void_ratio if method == "raster" else exact_void_ratio
    kw = {"pixels_per_diameter": 30} if method == "raster" else {}
    whole = fn(*common, [spec], **kw)
    assert float(whole.void_ratio[0]) == pytest.approx(e, rel=1e-9 if method == "exact" else 1e-12)
    # with a homogeneous packing the band's solid share is close to its volume share
    assert float(part.alpha_volume) == pytest.approx(alpha, rel=0.035)   # measured 1.2 %, margin 3x


def test_void_errors(squares):
    sq = squares
    with pytest.raises(MeasureError, match="pixels_per_diameter"):
        raster_void_ratio(*args(sq), [rect_poly((0, 0, 1e-3, 1e-3))], pixels_per_diameter=1.0)
    with pytest.raises(MeasureError, match="masks"):
        raster_void_ratio(*args(sq), [np.zeros((2, 2))])
    with pytest.raises(MeasureError, match="overlaps"):
        exact_void_ratio(*args(sq), [rect_poly((0, 0, 1e-3, 1e-3))], overlaps="maybe")
    with pytest.raises(MeasureError, match="method"):
        void_partition(*args(sq), [rect_poly((0, 0, 1e-3, 1e-3))], rect_poly((0, 0, 2e-3, 2e-3)),
                       method="guess")
