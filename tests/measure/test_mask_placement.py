"""Mask placement of the run analysis: the clearance kept from the crossing of an X (crossing_margin)."""

import numpy as np
import pytest

from dembench.measure import BandDetector, MeasureError
from dembench.measure import synthetic as sy
from dembench.measure.analysis import RunAnalysis
from dembench.measure.masks import band_masks
from dembench.frame import Frame
from dembench.measure.trajectory import make_trajectory


@pytest.fixture(scope="module")
def x_case():
    """An X of two 7 d bands at 56 / 124 deg in 3000 pentagons, detected on the reference configuration."""
    shapes, X, A = sy.pentagon_packing(3000, seed=8)
    d = shapes.mean_diameter
    width = 7.0 * d
    _, rot = sy.conjugate_x(X, X.mean(axis=0), np.radians(56.0), width, 0.3 * width)
    outline = sy.particle_outline(shapes, X, A, 0.5 * d)
    bands = BandDetector(max_bands=2).compute(X, np.abs(rot))
    assert bands.sizes["band"] == 2
    return dict(X=X, d=d, outline=outline, bands=bands)


def test_crossing_margin_validates(x_case):
    c = x_case
    for bad, match in ((-0.5, r"crossing_margin = -0.5: allowed range \[0, inf\)"),
                       (float("nan"), r"crossing_margin = nan: allowed range \[0, inf\)"),
                       ("1", "crossing_margin = '1': must be a number")):
        with pytest.raises(MeasureError, match=match):
            band_masks(c["bands"], c["X"], c["outline"], c["d"], crossing_margin=bad)
        with pytest.raises(MeasureError, match=match):
            RunAnalysis(crossing_margin=bad)


# band_masks(...) of x_case with the rule before crossing_margin existed (main at ca98fb5)
BEFORE = {"A1": ([616, 685, 754, 857, 927, 996, 1100, 1169, 1239, 1341,
                  1407, 1337, 1234, 1165, 1061, 992, 922, 853, 750, 681], [648, 1375]),
          "B2": ([1343, 1243, 1176, 1075, 1008, 942, 875, 775, 708, 607,
                  713, 779, 846, 946, 1013, 1114, 1181, 1247, 1347, 1414], [1379, 677])}


def test_default_crossing_margin_keeps_the_masks_of_before(x_case):
    c = x_case
    for kw in ({}, {"crossing_margin": 0.0}):
        found = {m.name: m for _, m in band_masks(c["bands"], c["X"], c["outline"], c["d"], **kw)}
        assert sorted(found) == ["A1", "A2", "B1", "B2"]
        for name, (ids, axis) in BEFORE.items():
            assert found[name].particle_ids.tolist() == ids
            assert found[name].axis_ids.tolist() == axis


def test_a_larger_crossing_margin_never_brings_a_mask_closer_to_the_other_band(x_case):
    """Distance of each mask's vertex particles (and of the particles inside) to the other band's line.

    The unsnapped rectangle keeps half the other band's width plus the margin; vertices are
    snapped to the nearest particle, at most the lattice's covering radius (1.18 d / sqrt 3 =
    0.68 d) away. Measured: the closest vertex is 0.3-0.8 d beyond the other band's edge at
    margin 0 and (margin - 0.2 d) or more at every margin.
    """
    c = x_case
    X, d, bands = c["X"], c["d"], c["bands"]
    start, end, width = bands.start.values, bands.end.values, bands.width.values

    def clearance(m):
        out = {}
        for label, mask in band_masks(bands, X, c["outline"], d, crossing_margin=m):
            o = 1 - (ord(label) - ord("A"))
            t = (end[o] - start[o]) / np.hypot(*(end[o] - start[o]))
            n = np.array([-t[1], t[0]])
            def gap(p):
                return (np.abs((p - start[o]) @ n).min() - 0.5 * width[o]) / d
            out[mask.name] = (gap(X[mask.particle_ids]), gap(X[mask.contains(X, X)]))
        return out

    margins = [0.0, 0.5, 1.0, 2.0, 3.0, 4.0]
    got = [clearance(m) for m in margins]
    for m, g in zip(margins, got):
        assert sorted(g) == ["A1", "A2", "B1", "B2"]
        assert min(v[0] for v in g.values()) >= m - 0.68
    assert max(v[0] for v in got[0].values()) < 1.0        # without a margin the masks reach the edge
    for before, after in zip(got, got[1:]):
        for name in before:
            assert after[name][0] >= before[name][0] - 1e-12
            assert after[name][1] >= before[name][1] - 1e-12


def test_active_fraction_validates():
    for kw, match in (
            ({"active_fraction": 1.5}, r"active_fraction = 1.5: allowed range \[0, 1\]"),
            ({"active_fraction": -0.1}, "active_fraction = -0.1: allowed range"),
            ({"active_window": 0.0}, r"active_window = 0.0: allowed range \(0, 1\]")):
        with pytest.raises(MeasureError, match=match):
            RunAnalysis(**kw)


def test_masks_only_on_the_band_that_still_shears():
    """An X whose band B stops slipping half way: B's masks are left out (active_fraction 0.5).

    Band A (56 deg) is made looser (every 3rd particle removed) and slips steadily to 0.3 w;
    band B slips as much but only in the first half, so both are equally visible in the
    rotation at the last frame. Over the last third of the frames A shears by 0.1, B by 0.
    """
    shapes, X, A = sy.pentagon_packing(3000, seed=8)
    d = shapes.mean_diameter
    c, width, a = X.mean(axis=0), 7.0 * d, np.radians(56.0)
    in_a = np.abs(sy.band_profile(X, c, a, width)) < 0.5
    keep = ~(in_a & (np.arange(len(X)) % 3 == 0))
    sh = sy.Shapes(shapes.shape_index[keep], shapes.local_vertices, shapes.n_vertices, shapes.shape_area)
    X, A = X[keep], A[keep]
    ol0 = sy.particle_outline(sh, X, A, 0.5 * d)
    s_a = np.linspace(0.0, 0.3, 7) * width
    s_b = np.array([0.0, 0.1, 0.2, 0.3, 0.3, 0.3, 0.3]) * width

    def move(p, k):
        u = (sy.band_displacement(p, c, a, width, -s_a[k])
             + sy.band_displacement(p, c, np.pi - a, width, s_b[k]))
        rot = sy.band_rotation(p, c, a, width, -s_a[k]) + sy.band_rotation(p, c, np.pi - a, width, s_b[k])
        return p + u, rot

    frames = [Frame(time=float(k), positions=move(X, k)[0], angles=A + move(X, k)[1],
                    boundary=move(ol0, k)[0]) for k in range(7)]
    traj = make_trajectory(sh, frames)
    both = RunAnalysis(exact_every=0, fabric=False, active_fraction=0.0).compute(traj)
    active = RunAnalysis(exact_every=0, fabric=False).compute(traj)      # the default 0.5
    assert list(both.mask.values) == ["A1", "A2", "B1", "B2"] and list(active.mask.values) == ["A1", "A2"]
    for loc in (both, active):
        np.testing.assert_allclose(loc.band_active_shear.values, [0.1, 0.0], atol=2e-3)
    assert both.band_active.values.tolist() == [1, 1] and active.band_active.values.tolist() == [1, 0]
    assert "inactive band(s) without masks: B" in active.attrs["notes"]
    # the union is band A alone (widened to min_particles on A's arms), looser than with B mixed in
    np.testing.assert_allclose(active.e_s.values, active.band_void_ratio.sel(band="A").values, rtol=1e-12)
    assert np.all(active.e_s.values > both.e_s.values + 0.03)
    assert active.n_particles_s.values[-1] >= 150
