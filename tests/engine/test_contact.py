"""Contact geometry against shapely and the energy consistency of the contact law."""
import numpy as np
import pytest
import shapely.geometry as sg
from scipy.spatial import ConvexHull, QhullError
from hypothesis import assume, given, settings, strategies as st

from dembench.engine import ContactLaw, LineWall, Particles, Scene, Simulation, overlap
from dembench.engine.overlap import overlap_area_gradient
from dembench.geometry import ShapeTable, polygon_centroid, validate_polygon
from dembench.validation.reference import (area_gradient_fd, clipped_overlap, moved_area,
                                           random_convex_polygon, shapely_overlap)


def convex_polygons():
    return st.builds(lambda seed, scale, cx, cy: random_convex_polygon(
        np.random.default_rng(seed), scale=scale, center=(cx, cy)),
        st.integers(0, 2 ** 32 - 1), st.floats(0.2, 2.0), st.floats(-1.5, 1.5),
        st.floats(-1.5, 1.5))


@settings(max_examples=200, deadline=None)
@given(convex_polygons(), convex_polygons())
def test_overlap_matches_shapely(p, q):
    """Relative error < 1e-9; slivers (overlap < 1e-4 of the smaller polygon) are
    ill-conditioned for any method and are held to rounding of the coordinates."""
    area, c, smaller = shapely_overlap(p, q)
    o = overlap(p, q)
    scale2 = max(np.abs(p).max(), np.abs(q).max()) ** 2
    if area < 1e-4 * smaller:
        assert abs(o["area"] - area) <= 1e-13 * scale2
        return
    assert abs(o["area"] - area) <= 1e-9 * area
    # both centroids carry rounding of the coordinates amplified by scale^2 / area
    tol = 1e-9 * np.sqrt(area) + 1e-13 * scale2 / np.sqrt(area)
    assert np.hypot(*(o["centroid"] - c)) <= tol



def _snapped(poly, grid):
    """The convex hull (CCW) of ``poly`` snapped to a grid, or None when it degenerates."""
    pts = np.unique(np.round(poly / grid) * grid, axis=0)
    try:
        return pts[ConvexHull(pts).vertices]
    except (QhullError, ValueError):
        return None


@settings(max_examples=300, deadline=None)
@given(convex_polygons(), convex_polygons(), st.sampled_from([0.0, 0.25, 0.5]))
def test_overlap_is_bitwise_the_clip_of_every_edge_by_every_plane(p, q, grid):
    """The engine skips plane tests it can prove unneeded; the values must not move a bit.

    ``grid`` > 0 snaps both polygons to a grid, which gives shared vertices and collinear
    edges: the cases the points-on-a-line rule decides.
    """
    if grid:
        p, q = _snapped(p, grid), _snapped(q, grid)
        assume(p is not None and q is not None)
    for a, b in ((p, q), (q, p)):
        o, ref = overlap(a, b), clipped_overlap(a, b)
        assert o["n_cross"] == ref["n_cross"]
        for key in ("area", "centroid", "chord", "point"):
            assert np.array_equal(o[key], ref[key]), key


@settings(max_examples=150, deadline=None)
@given(convex_polygons(), convex_polygons(), st.floats(-np.pi, np.pi))
def test_area_gradient_matches_finite_differences(p, q, angle):
    c = q.mean(axis=0)
    q0 = q - c
    # inputs chosen by shapely, not by the code under test: boundaries that cross, and
    # no near-total overlap (its crossings are ill-defined and the guard refuses it)
    sp, sq = sg.Polygon(p), sg.Polygon(q)
    area = sp.intersection(sq).area
    assume(1e-3 < area < 0.9 * min(sp.area, sq.area) and sp.boundary.intersects(sq.boundary))
    grad, dth = overlap_area_gradient(p, q, c)
    h = 1e-6
    fd = area_gradient_fd(p, q0, c, h)
    exact = np.array([*grad, dth])
    # finite differences fail where a vertex crosses an edge within +-h
    assume(abs(moved_area(p, q0, c, 2 * h) - 2 * moved_area(p, q0, c, h)
               + moved_area(p, q0, c)) < 1e-6)
    assert np.max(np.abs(fd - exact)) <= 1e-6 * np.linalg.norm(exact)


def test_shared_collinear_edge_counted_once():
    a = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    b = a + [0.5, 0.0]
    assert overlap(a, b)["area"] == pytest.approx(0.5, rel=1e-14)
    assert overlap(a, a)["area"] == pytest.approx(1.0, rel=1e-14)


def _two(p, q, kn=1e6):
    shapes = ShapeTable.from_polygons([p, q])
    cp, cq = polygon_centroid(validate_polygon(p)), polygon_centroid(validate_polygon(q))
    parts = Particles(shapes, [0, 1], [cp, cq], density=1000.0)
    return Simulation(Scene(parts, ContactLaw(kn), [], []), guard_overlap_fraction=0.9), cp, cq


def test_kernel_force_is_minus_gradient_of_potential():
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(50):
        p = random_convex_polygon(rng, scale=1.0)
        q = random_convex_polygon(rng, scale=0.8, center=rng.uniform(-1, 1, 2))
        o = overlap(p, q)
        if o["area"] < 1e-3 or o["n_cross"] == 0 or o["area"] > 0.8 * min(
                sg.Polygon(p).area, sg.Polygon(q).area):
            continue
        sim, cp, cq = _two(p, q)
        c = sim.neighbours.pair_c[0]
        grad, dth = overlap_area_gradient(p, q, cq)
        expected_force_on_q = -c * o["area"] * grad
        expected_torque_on_q = -c * o["area"] * dth
        np.testing.assert_allclose(sim.state.forces[1], expected_force_on_q, rtol=1e-9,
                                   atol=1e-12 * np.abs(expected_force_on_q).max())
        assert sim.state.torques[1] == pytest.approx(expected_torque_on_q, rel=1e-8,
                                              abs=1e-12 * abs(expected_force_on_q).max())
        np.testing.assert_allclose(sim.state.forces[0], -sim.state.forces[1], rtol=1e-14)
        checked += 1
    assert checked > 10


def test_face_face_force_is_linear_in_depth_and_vertex_face_cubic():
    """The law of docs/contact-law.md: F = k_n (l/L)^2 d flat, 2 k_n tan^2(a/2) d^3 / L^2 vertex."""
    kn = 1e7
    sq = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]) * 0.01
    shapes = ShapeTable.from_polygons([sq])
    size = shapes.equivalent_diameter[0]
    for d in (1e-6, 2e-6, 4e-6):
        p = Particles(shapes, [0], [[0.0, 0.005 - d]], density=1000.0)
        sim = Simulation(Scene(p, ContactLaw(kn), [LineWall((0, 0), (0, 1))], []))
        assert sim.state.forces[0, 1] == pytest.approx(kn * (0.01 / size) ** 2 * d, rel=1e-9)
        p = Particles(shapes, [0], [[0.0, 0.005 * np.sqrt(2) - d]], [np.pi / 4], density=1000.0)
        sim = Simulation(Scene(p, ContactLaw(kn), [LineWall((0, 0), (0, 1))], []))
        assert sim.state.forces[0, 1] == pytest.approx(2 * kn * 1.0 * d ** 3 / size ** 2, rel=1e-6)


def test_many_crossings_give_the_exact_derivatives():
    """Two squares at 45 deg cross 8 times; a near vertex-vertex pair crosses 4 times."""
    from dembench.geometry import regular_polygon
    p4 = np.array([[0.00294231542350776, 0.00938569827464804],
                   [0.00342735271886513, 0.0094987188409525],
                   [0.00328315315673258, 0.01021821108559895],
                   [0.00272281061201328, 0.01045285706873911],
                   [0.00245472598681109, 0.0100089186091108]])
    q4 = np.array([[0.00342633907848627, 0.00949845769745725],
                   [0.00396822591670585, 0.00964182492861364],
                   [0.00411188486124786, 0.01009562511617829],
                   [0.00372995403607106, 0.01024628050114702],
                   [0.00334271735117378, 0.00992294974081707]])
    cases = [(regular_polygon(4, 1.0), regular_polygon(4, 1.0, np.pi / 4) + [1e-3, 2e-3], 8),
             (p4, q4, 4)]
    for p, q, n_cross in cases:
        o = overlap(p, q)
        assert o["n_cross"] == n_cross
        c = polygon_centroid(q)
        grad, dth = overlap_area_gradient(p, q, c)
        h = 1e-4 * np.sqrt(o["area"])
        hr = h / np.hypot(*(o["point"] - c))  # moves the overlap by about h
        fd = area_gradient_fd(p, q - c, c, h, hr)
        np.testing.assert_allclose(grad, fd[:2], rtol=1e-6, atol=1e-6 * np.abs(fd[:2]).max())
        assert dth == pytest.approx(fd[2], rel=1e-5,
                                    abs=1e-6 * np.abs(fd[:2]).max() * np.sqrt(o["area"]))


def test_cancelling_crossings_give_no_force_not_nan():
    """Two squares at 45 deg about one centre: sum E = sum L, so dS/dx = 0."""
    from dembench.engine import kernels as K
    from dembench.geometry import regular_polygon
    o = overlap(regular_polygon(4, 1.0), regular_polygon(4, 1.0, np.pi / 4))
    assert o["n_cross"] == 8 and np.allclose(o["chord"], 0.0)
    out = K.contact_law(o["area"], 0.0, 0.0, 1.0, 0.1, -0.2, 1.0, 1e-3, 1e-4,
                        np.array([0.5, 1.0]), np.array([0.3]))
    assert np.all(np.isfinite(out))
    assert out[0] == 0.0 and out[1] == 0.0 and out[4] == 1e-3
