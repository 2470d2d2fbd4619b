import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial import Delaunay

from dembench.measure import (decompose, deformation_gradient, delaunay_triangles,
                              finite_difference_velocities, least_squares_gradient,
                              resolved_shear_rate, shear_strain_field, sized_triangles,
                              velocity_gradient)

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)


def naive_gradient(x, v, tri):
    """Reference: solve L X = V triangle by triangle with numpy.linalg."""
    out = np.empty((len(tri), 2, 2))
    for k, (a, b, c) in enumerate(tri):
        X = np.column_stack([x[b] - x[a], x[c] - x[a]])
        V = np.column_stack([v[b] - v[a], v[c] - v[a]])
        out[k] = np.linalg.solve(X.T, V.T).T
    return out


def thinned_cloud(seed, n):
    """n uniform points in the unit square, greedily thinned to a separation of 0.03."""
    pts = np.random.default_rng(seed).uniform(size=(n, 2))
    keep = []
    for p in pts:
        if all(np.hypot(*(p - q)) > 0.03 for q in keep):
            keep.append(p)
    return np.array(keep)


def clouds():
    """Thinned clouds of at least 3 points spanning two dimensions (qhull refuses flat ones)."""
    return st.builds(thinned_cloud, st.integers(0, 2**32 - 1), st.integers(4, 40)).filter(
        lambda p: len(p) >= 3 and np.linalg.svd(p - p.mean(axis=0), compute_uv=False)[1] > 1e-3)


def naive_quality_triangles(x, min_angle):
    """Reference: scipy's Delaunay simplices whose smallest angle (numpy arccos) is >=
    min_angle, as sets of particle ids; and those within 1e-6 deg of it (either way)."""
    keep, edge = set(), set()
    for tri in Delaunay(x).simplices:
        p = x[tri]
        angles = []
        for k in range(3):
            a, b = p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]
            cos = a @ b / (np.hypot(*a) * np.hypot(*b))
            angles.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
        if abs(min(angles) - min_angle) < 1e-6:
            edge.add(frozenset(tri))
        elif min(angles) > min_angle:
            keep.add(frozenset(tri))
    return keep, edge


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(pts=clouds(),
       L0=arrays(np.float64, (2, 2), elements=finite).filter(lambda a: np.linalg.norm(a) > 1e-3),
       c=arrays(np.float64, (2,), elements=finite),
       log_scale=st.floats(-4.0, 2.0), log_rate=st.floats(-3.0, 3.0),
       offset=arrays(np.float64, (2,), elements=st.floats(-2.0, 2.0)))
# found by hypothesis in CI: a small L0 beside c = 1 (2.0e-12 against the old flat 1e-12)
@example(pts=thinned_cloud(0, 21), L0=np.array([[0.0, 2.0 ** -9], [2.0 ** -9, 2.0 ** -9]]),
         c=np.array([1.0, 1.0]), log_scale=0.0, log_rate=0.0, offset=np.array([0.0, 0.0]))
def test_affine_field_is_recovered_exactly(pts, L0, c, log_scale, log_rate, offset):
    """For v = L0 x + c every accepted triangle gives L0 to rounding (relative, Frobenius).

    The accepted triangles are those of the naive reference, counter-clockwise.
    Rounding: the velocity differences across a triangle (|L0| h, h its shortest
    edge) are taken from velocities of size max|v|, so they carry a relative error
    of eps max|v| / (|L0| h), amplified by at most ~4 for triangles of angles >= 15
    deg; the bound is 16 times that, and at least 1e-12.
    """
    scale, rate = 10.0 ** log_scale, 10.0 ** log_rate
    x = (pts + offset) * scale
    L0 = L0 * rate
    v = x @ L0.T + c * rate * scale
    ts = delaunay_triangles(x, min_angle=15.0)
    want, edge = naive_quality_triangles(x, 15.0)
    got = {frozenset(t) for t in ts.triangles}
    assert got - edge == want
    e1, e2 = x[ts.triangles[:, 1]] - x[ts.triangles[:, 0]], x[ts.triangles[:, 2]] - x[ts.triangles[:, 0]]
    assert np.all(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0)
    L = velocity_gradient(x, v, ts.triangles).values
    err = np.linalg.norm(L - L0, axis=(1, 2)) / np.linalg.norm(L0)
    if len(ts.triangles):
        h = np.min(np.hypot(*np.moveaxis(np.concatenate([e1, e2, e2 - e1]), 1, 0)))
        rounding = np.finfo(float).eps * np.abs(v).max() / (np.linalg.norm(L0) * h)
        assert err.max() <= max(1e-12, 16.0 * rounding)


def test_kernel_matches_naive_reference(packing):
    shapes, x, _ = packing
    rng = np.random.default_rng(0)
    v = rng.normal(size=x.shape)
    tri = delaunay_triangles(x).triangles
    L = velocity_gradient(x, v, tri)
    assert L.dims == ("triangle", "i", "j") and L.attrs["units"] == "1/s"
    np.testing.assert_allclose(L.values, naive_gradient(x, v, tri), rtol=1e-10, atol=1e-10)


def test_sized_triangles_exact_for_affine(packing):
    shapes, x, _ = packing
    L0 = np.array([[0.3, -1.2], [0.7, -0.1]])
    v = x @ L0.T + np.array([2.0, -1.0])
    ts = sized_triangles(x, size=3.0, particle_diameter=shapes.mean_diameter)
    L = velocity_gradient(x, v, ts.triangles).values
    assert np.max(np.abs(L - L0)) <= 1e-12 * np.linalg.norm(L0)


def test_rigid_rotation_gives_zero_rate_of_deformation(packing):
    _, x, _ = packing
    omega = 0.37
    c = x.mean(axis=0)
    r = x - c
    v = omega * np.column_stack([-r[:, 1], r[:, 0]]) + np.array([0.01, -0.02])
    ts = delaunay_triangles(x)
    out = decompose(velocity_gradient(x, v, ts.triangles))
    assert np.max(np.abs(out.D.values)) <= 1e-12 * omega
    np.testing.assert_allclose(out.spin.values, omega, rtol=1e-12)
    assert np.max(np.abs(out.max_shear_rate.values)) <= 1e-12 * omega


def test_decompose_simple_shear_and_band_resolution():
    g = 2.5
    for a in np.radians([0.0, 30.0, 55.0, 120.0]):
        t = np.array([np.cos(a), np.sin(a)])
        n = np.array([-t[1], t[0]])
        L = g * np.outer(t, n)[None]
        out = decompose(L)
        np.testing.assert_allclose(out.max_shear_rate.values, g, rtol=1e-12)
        np.testing.assert_allclose(out.volumetric_rate.values, 0.0, atol=1e-12)
        np.testing.assert_allclose(out.spin.values, -g / 2, rtol=1e-12)
        # the slipping line is the band, not its conjugate
        da = (out.slip_angle.values[0] - a + np.pi / 2) % np.pi - np.pi / 2
        assert abs(da) < 1e-9
        np.testing.assert_allclose(resolved_shear_rate(out.D.values, a), g, rtol=1e-12)
        np.testing.assert_allclose(resolved_shear_rate(out.D.values, a + np.pi / 2), -g, rtol=1e-12)
        np.testing.assert_allclose(resolved_shear_rate(out.D.values, a + np.pi / 4), 0.0, atol=1e-12)


def test_pure_shear_principal_directions():
    L = np.array([[[-1.0, 0.0], [0.0, 1.0]]])
    out = decompose(L)
    np.testing.assert_allclose(out.principal_angle.values, np.pi / 2)
    np.testing.assert_allclose(out.max_shear_rate.values, 2.0)


def test_least_squares_exact_for_affine_and_less_noisy(packing):
    shapes, x, _ = packing
    d = shapes.mean_diameter
    L0 = np.array([[0.0, 1.0], [0.0, 0.0]])
    v = x @ L0.T
    ls = least_squares_gradient(x, v, radius=2.5 * d)
    assert np.all(np.isfinite(ls.L.values))       # every particle has enough neighbours
    assert np.max(np.abs(ls.L.values - L0)) < 1e-12
    rng = np.random.default_rng(1)
    vn = v + rng.normal(scale=0.05 * d, size=v.shape)
    tri = delaunay_triangles(x).triangles
    e_tri = np.std(velocity_gradient(x, vn, tri).values[:, 0, 1])
    e_ls = np.nanstd(least_squares_gradient(x, vn, radius=2.5 * d).L.values[:, 0, 1])
    assert e_ls < 0.2 * e_tri                    # measured 0.16 (docs/local-measures.md)


def test_finite_difference_velocities():
    t = np.array([0.0, 0.1, 0.2, 0.4, 0.5])
    x0 = np.array([[0.0, 1.0], [2.0, -1.0]])
    vel = np.array([[1.0, 2.0], [-3.0, 0.5]])
    pos = x0[None] + t[:, None, None] * vel[None]
    for scheme in ("central", "forward", "backward"):
        v = finite_difference_velocities(pos, t, scheme)
        np.testing.assert_allclose(v.values, np.broadcast_to(vel, v.shape), rtol=1e-12)
    # central difference is exact at interior frames for quadratic motion on an even grid
    te = np.linspace(0.0, 1.0, 6)
    acc = np.array([[0.5, -1.0], [2.0, 0.0]])
    pos = x0[None] + te[:, None, None] * vel[None] + 0.5 * te[:, None, None] ** 2 * acc[None]
    v = finite_difference_velocities(pos, te, "central").values
    exact = vel[None] + te[:, None, None] * acc[None]
    np.testing.assert_allclose(v[1:-1], exact[1:-1], rtol=1e-12)


def test_deformation_gradient_and_total_shear_strain(packing):
    _, X, _ = packing
    gamma = 1.7
    F0 = np.array([[1.0, gamma], [0.0, 1.0]])
    x = X @ F0.T
    tri = delaunay_triangles(X).triangles
    F = deformation_gradient(X, x, tri).values
    np.testing.assert_allclose(F, np.broadcast_to(F0, F.shape), atol=1e-12)
    sf = shear_strain_field(X, x, tri)
    np.testing.assert_allclose(sf.shear_strain.values[np.isfinite(sf.shear_strain.values)], gamma, rtol=1e-12)
    np.testing.assert_allclose(sf.areal_strain_triangle.values, 0.0, atol=1e-12)
    # rigid rotation: no shear strain at any magnitude
    c, s = np.cos(2.0), np.sin(2.0)
    xr_ = X @ np.array([[c, -s], [s, c]]).T
    assert np.nanmax(shear_strain_field(X, xr_, tri).shear_strain.values) < 1e-12
