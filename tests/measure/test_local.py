import numpy as np
import pytest

from dembench.frame import Frame
from dembench.measure import (BandDetector, LocalMeasures, Mask, MeasureError, make_trajectory,
                              points_in_polygon,
                              shear_strain_field)
from dembench.measure import synthetic as sy
from references import particle_polygons, shapely_void_ratios


def band_frames(c, n_frames):
    # one full period of the oscillating rate: the trapezoid rule is then spectrally accurate,
    # so use 1.5 periods to make the output interval matter
    times = np.linspace(0.0, 1.0, n_frames)
    return sy.shear_band_frames(c["X"], c["A"], c["centre"], c["angle"], c["width"], times,
                                c["mean_rate"], amplitude=0.6, period=0.7)


def expected_gamma(c, t):
    slip, _ = sy.oscillating_slip(np.asarray(t), c["mean_rate"], 0.6, 0.7)
    return slip / c["width"]


@pytest.fixture(scope="module")
def detected_mask(band_case):
    c = band_case
    frames = band_frames(c, 3)
    x = frames[-1].positions
    strain = shear_strain_field(c["X"], x).shear_strain.values
    band = BandDetector(max_bands=1).compute(x, strain).isel(band=0)
    return Mask.from_band(band, x, length_fraction=0.5, width_fraction=0.6)


# measured (stored, finite_difference): error of the strain 2.0e-3, 6.4e-5; change on
# halving the output interval 1.5e-3, 3.8e-12; invariant 4.7e-4, 4e-16 (margins ~3x)
@pytest.mark.parametrize("velocities, tol, tol_halving", [
    ("stored", 6e-3, 4.5e-3), ("finite_difference", 2e-4, 1e-11)])
def test_accumulated_shear_strain_matches_prescribed(band_case, detected_mask, velocities, tol,
                                                     tol_halving):
    c = band_case
    res = {}
    for n in (21, 41):
        frames = band_frames(c, n)
        lm = LocalMeasures([detected_mask], velocities=velocities, void_method=None, specimen=None)
        res[n] = lm.run_frames(c["shapes"], frames)
    g21 = res[21].gamma.values[:, 0]
    g41 = res[41].gamma.values[:, 0]
    want = expected_gamma(c, res[21].time.values)
    assert abs(g21[-1] / want[-1] - 1) < tol
    assert np.max(np.abs(g21[1:] - want[1:])) < tol * want[-1]
    assert abs(g41[-1] / g21[-1] - 1) < tol_halving
    np.testing.assert_allclose(g41[::2], g21, atol=tol_halving * want[-1])
    inv = res[41].accumulated_shear_invariant.values[-1, 0]
    assert abs(inv / want[-1] - 1) < tol / 4
    assert np.all(res[41].n_triangles.values[1:] > 20)   # finite differences: no rate at frame 0


def test_local_measures_on_a_trajectory_dataset(band_case, detected_mask):
    c = band_case
    frames = band_frames(c, 6)
    rng = np.random.default_rng(0)
    # fake contacts: Delaunay-neighbour pairs closer than 1.25 d, forces along the branch
    from scipy.spatial import cKDTree

    for fr in frames:
        pairs = cKDTree(fr.positions).query_pairs(1.25 * c["d"], output_type="ndarray")
        b = fr.positions[pairs[:, 1]] - fr.positions[pairs[:, 0]]
        fr.contact_i, fr.contact_j = pairs[:, 0], pairs[:, 1]
        fr.contact_point = fr.positions[pairs[:, 0]] + 0.5 * b
        fr.contact_normal = b / np.hypot(*b.T)[:, None]
        fr.contact_force = 1.0 * fr.contact_normal * rng.uniform(0.5, 1.5, (len(b), 1))
    ds = make_trajectory(c["shapes"], frames)
    other = Mask.from_polygon(c["X"][[10, 60, 300]], frames[0].positions, name="corner")
    lm = LocalMeasures([detected_mask, other], void_method="both", pixels_per_diameter=24,
                       specimen=None)
    res = lm.run(ds)
    assert res.sizes["frame"] == 6 and list(res.mask.values) == ["band0", "corner"]
    with pytest.raises(MeasureError, match=r"frames: \[6\] outside the trajectory's frames 0\.\.5"):
        lm.run(ds, frames=[0, 6])
    for name in res.data_vars:
        assert "units" in res[name].attrs and "long_name" in res[name].attrs, name
    assert res.L.dims == ("frame", "mask", "i", "j")
    # raster at 24 px/diameter against exact clipping: measured 1.3e-3 on the band mask,
    # 1.6e-3 on the 82-particle corner mask (margin 3x)
    np.testing.assert_allclose(res.void_ratio, res.void_ratio_exact, atol=4.9e-3)
    assert np.all(res.coordination.sel(mask="band0").values > 2)
    assert np.all(res.stress.sel(mask="band0", i="x", j="x").values > 0)
    # mean spin inside the band is the continuum spin -g/2 (positive rates here)
    _, rate = sy.oscillating_slip(res.time.values, c["mean_rate"], 0.6, 0.7)
    np.testing.assert_allclose(res.spin.sel(mask="band0").values, -0.5 * rate / c["width"], rtol=1e-9)
    # particle rotation in the band follows -gamma/2
    np.testing.assert_allclose(res.rotation_mean.sel(mask="band0").values[-1],
                               -0.5 * expected_gamma(c, res.time.values[-1]), rtol=1e-12)  # 4e-16
    # velocities from positions: interval rates are exact averages over each interval, so
    # the sum is exact even with 6 frames, where the trapezoidal rule on stored rates is not
    res_fd = LocalMeasures([detected_mask], velocities="finite_difference", void_method=None,
                           specimen=None).run(ds.drop_vars("velocity"))
    want = expected_gamma(c, res.time.values[-1])
    assert res_fd.gamma.values[-1, 0] == pytest.approx(want, rel=2e-4)   # 6.4e-5, margin 3x


def test_rigid_motion_accumulates_no_strain(packing):
    shapes, X, A = packing
    c = X.mean(axis=0)
    frames = []
    for t in np.linspace(0.0, 2.0, 9):
        th = 0.8 * t
        R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        x = (X - c) @ R.T + c + np.array([1e-3, 0.0]) * t
        r = x - c
        v = 0.8 * np.column_stack([-r[:, 1], r[:, 0]]) + np.array([1e-3, 0.0])
        frames.append(Frame(time=t, positions=x, angles=A + th, velocities=v))
    d = shapes.mean_diameter
    m = Mask.from_polygon(c + 8 * d * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]), X)
    res = LocalMeasures(m, void_method="raster", pixels_per_diameter=16, specimen=None).run_frames(
        shapes, frames)
    assert np.max(np.abs(res.gamma.values)) < 1e-12
    assert np.max(np.abs(res.D.values)) < 1e-12
    np.testing.assert_allclose(res.spin.values, 0.8, rtol=1e-12)
    np.testing.assert_allclose(res.rotation_mean.values[:, 0], 0.8 * res.time.values, atol=1e-12)
    # the void ratio of a rigidly moving mask is constant up to rasterization noise
    assert np.ptp(res.void_ratio.values) < 7e-3        # measured 2.3e-3, margin 3x
    turned = res.band_direction.values[:, 0] - res.band_direction.values[0, 0] - 0.8 * res.time.values
    np.testing.assert_allclose((turned + np.pi / 2) % np.pi - np.pi / 2, 0.0, atol=1e-9)


def test_local_measures_validate(detected_mask):
    with pytest.raises(MeasureError, match="masks"):
        LocalMeasures([])
    with pytest.raises(MeasureError, match="names must be unique"):
        LocalMeasures([detected_mask, detected_mask])
    with pytest.raises(MeasureError, match="velocities"):
        LocalMeasures(detected_mask, velocities="magic")
    with pytest.raises(MeasureError, match="triangles"):
        LocalMeasures(detected_mask, triangles="voronoi")
    with pytest.raises(MeasureError, match="pixels_per_diameter"):
        LocalMeasures(detected_mask, pixels_per_diameter=0.5)
    with pytest.raises(MeasureError, match="specimen.*hull"):
        LocalMeasures(detected_mask, specimen="hull")
    with pytest.raises(MeasureError, match="bands"):
        LocalMeasures(detected_mask, bands=["A", "B"])
    with pytest.raises(MeasureError, match="at most 6"):
        LocalMeasures([Mask(detected_mask.particle_ids, detected_mask.axis_ids, f"m{k}") for k in range(7)])


def test_ragged_contacts_round_trip_through_netcdf(tmp_path, packing):
    from dembench.io import read_frame

    shapes, X, A = packing
    rng = np.random.default_rng(3)
    frames = []
    for k, n in enumerate((5, 0, 7)):
        ci = rng.integers(0, 100, n)
        fr = Frame(time=0.1 * k, positions=X + k * 1e-5, angles=A, velocities=np.zeros_like(X),
                   contact_i=ci, contact_j=np.where(rng.random(n) < 0.3, -1, ci + 1),
                   contact_point=rng.normal(size=(n, 2)), contact_force=rng.normal(size=(n, 2)))
        frames.append(fr)
    path = tmp_path / "trajectory.nc"
    make_trajectory(shapes, frames).to_netcdf(path)
    import xarray as xr

    with xr.open_dataset(path) as ds:
        for k, fr in enumerate(frames):
            got = read_frame(ds, k)
            np.testing.assert_array_equal(got.contact_i, fr.contact_i)
            np.testing.assert_array_equal(got.contact_j, fr.contact_j)
            np.testing.assert_allclose(got.contact_force, fr.contact_force)
            np.testing.assert_allclose(got.positions, fr.positions)
        assert got.time == pytest.approx(0.2)
        assert got.step is None and got.contact_overlap is None
        with pytest.raises(IndexError, match="frame 3"):
            read_frame(ds, 3)


def test_x_pattern_two_masks_end_to_end():
    shapes, X, A = sy.pentagon_packing(3000, seed=8)
    d = shapes.mean_diameter
    width, c = 7.0 * d, X.mean(axis=0)
    frames = []
    for k, s in enumerate(np.linspace(0.0, 1.0, 5)):
        u = sy.x_band_displacement(X, c, np.radians(56.0), width, s * width)
        frames.append(Frame(time=float(k), positions=X + u, angles=A))
    strain = shear_strain_field(X, frames[-1].positions).shear_strain.values
    bands = BandDetector(max_bands=2).compute(X, strain)
    assert bands.sizes["band"] == 2
    # one mask per arm, on either side of the crossing, so that each sees one band only
    masks = [Mask.from_band(bands.isel(band=k), X, length_fraction=0.25, position=pos, name=f"b{k}{pos}")
             for k in range(2) for pos in (0.2, 0.8)]
    res = LocalMeasures(masks, bands=["A", "A", "B", "B"], velocities="finite_difference",
                        void_method=None, specimen=None).run_frames(shapes, frames)
    # each arm, away from the crossing, shears by s = 1 in total (|sign| depends on the arm)
    # measured 2.8e-3, 2.6e-3 and 1.5e-3, margins 3x
    np.testing.assert_allclose(np.abs(res.gamma.values[-1]), 1.0, rtol=9e-3)
    np.testing.assert_allclose(np.abs(res.band_gamma.values[-1]), 1.0, rtol=8e-3)
    assert res.gamma_s.values[-1] == pytest.approx(1.0, rel=4.5e-3)
    # the centre portion of an X band is the crossing, where both bands shear it
    centre = [Mask.from_band(bands.isel(band=k), X, length_fraction=0.2) for k in range(2)]
    both = LocalMeasures(centre, velocities="finite_difference", void_method=None,
                         specimen=None).run_frames(shapes, frames)
    assert np.all(np.abs(np.abs(both.gamma.values[-1]) - 1.0) > 0.1)


@pytest.mark.parametrize("triangles", ["sized", "fixed"])
def test_other_triangle_sets_are_exact_for_affine_flow(packing, triangles):
    from dembench.measure import delaunay_triangles

    shapes, X, A = packing
    L0 = np.array([[0.2, 0.5], [-0.1, -0.3]])
    d = shapes.mean_diameter
    frames = [Frame(time=t, positions=X, angles=A, velocities=X @ L0.T) for t in (0.0, 1.0)]
    tri = delaunay_triangles(X).triangles if triangles == "fixed" else "sized"
    m = Mask.from_polygon(X.mean(axis=0) + 6 * d * np.array([[-1, -1], [1, -1], [0, 1.5]]), X)
    res = LocalMeasures(m, triangles=tri, triangle_size=2.0, void_method=None,
                        specimen=None).run_frames(shapes, frames)
    np.testing.assert_allclose(res.L.values[:, 0], np.broadcast_to(L0, (2, 2, 2)), atol=1e-12)
    assert np.all(res.n_triangles.values > 10)


def wavy_specimen(n=2500, seed=4, removal_every=3):
    """A packing cut to a wavy (non-convex) outline, with a band that is looser by construction.

    In a band of 9 d at 55 deg every ``removal_every``-th particle (in lattice order) is
    removed, so its void ratio is well above the remainder's; particles with centroid
    outside the outline are removed, those crossing it are clipped by the measures.
    """
    shapes, X, A = sy.pentagon_packing(n, seed=seed)
    d = shapes.mean_diameter
    lo, hi = X.min(axis=0) + d, X.max(axis=0) - d
    y = np.linspace(lo[1], hi[1], 200)
    wave = 1.5 * d * np.sin(2 * np.pi * (y - lo[1]) / (12 * d))
    outline = np.vstack([np.column_stack([hi[0] - 1.5 * d + wave, y]),
                         np.column_stack([lo[0] + 1.5 * d - wave, y])[::-1]])
    centre, angle, width = 0.5 * (lo + hi), np.radians(55.0), 9.0 * d
    in_band = np.abs(sy.band_profile(X, centre, angle, width)) < 0.5
    keep = points_in_polygon(X, outline) & ~(in_band & (np.arange(len(X)) % removal_every == 0))
    sh = sy.Shapes(shapes.shape_index[keep], shapes.local_vertices, shapes.n_vertices, shapes.shape_area)
    return sh, X[keep], A[keep], in_band[keep], outline, d


def test_band_and_remainder_void_ratios_against_independent_references():
    """e_s and e_r against shapely on the same particles, and against the band's construction.

    A band/remainder split that is wrong (masks off the band, a specimen region other than
    the stored outline, e.g. its convex hull or bounding box) fails: the band is ~0.5 looser
    than the remainder and the outline's pockets hold ~5 % of the specimen area.
    """
    from dembench.measure.masks import band_masks

    sh, x, a, in_band, outline, d = wavy_specimen()
    bands = BandDetector(max_bands=1).compute(x, np.where(in_band, 0.3, 0.0))
    found = band_masks(bands, x, outline, d)
    masks = [m for _, m in found]
    assert len(masks) == 1 and masks[0].contains(x, x).sum() > 100
    frames = [Frame(time=float(t), positions=x, angles=a, boundary=outline) for t in (0.0, 1.0)]
    res = LocalMeasures(masks, bands=["A"], void_method="both", pixels_per_diameter=32,
                        velocities="finite_difference").run_frames(sh, frames)
    polygons = particle_polygons(sh.local_vertices, sh.n_vertices, sh.shape_index, x, a)
    e_ref, es_ref, er_ref = shapely_void_ratios(polygons, outline, [m.vertices(x) for m in masks])
    # exact clipping (pairwise overlaps) against the union of all particles: round-off
    for got, want in ((res.e_exact, e_ref), (res.e_s_exact, es_ref), (res.e_r_exact, er_ref)):
        np.testing.assert_allclose(got.values, want, rtol=1e-9)
    # raster at 32 px/diameter: ~5e-4 measured here, 3.5e-3 allowed (docs: <= 1.1e-3 at 25 px/d)
    for got, want in ((res.e, e_ref), (res.e_s, es_ref), (res.e_r, er_ref)):
        np.testing.assert_allclose(got.values, want, atol=3.5e-3)
    # by construction: the mask's void ratio counted by centroids (area / particle area - 1)
    inside = masks[0].contains(x, x)
    e_count = masks[0].area(x) / sh.particle_area[inside].sum() - 1.0
    assert abs(float(res.e_s[0]) - e_count) < 0.05   # 0.025 here: particles cut by the mask edge
    assert float(res.e_s[0]) - float(res.e_r[0]) > 0.3
    # the convex hull is not the specimen: it would add the pockets' void
    import shapely
    hull_area = shapely.Polygon(outline).convex_hull.area
    assert hull_area / shapely.Polygon(outline).area - 1 > 0.03
    # eq. (4) holds for these independently checked values
    assert float(res.alpha[0] * res.e_s[0] + (1 - res.alpha[0]) * res.e_r[0]) == pytest.approx(
        float(res.e[0]), abs=1e-12)
