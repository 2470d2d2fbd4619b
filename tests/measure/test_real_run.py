"""The run analysis on a real run: the README main job (1500 pentagons to 15 %), every 5th frame.

The copy (tests/measure/data/real_run, made by data/make_real_run.py) holds the real
engine's positions, angles and outlines; bands need about this many particles and this
much strain to form, more than a test can simulate in seconds.
"""

from pathlib import Path

import numpy as np
import pytest
import shapely

from dembench.io import open_series, open_trajectory, read_frame, read_static
from dembench.measure.analysis import RunAnalysis
from dembench.measure.global_measures import outline_solid_area
from references import particle_polygons, shapely_void_ratios

DATA = Path(__file__).parent / "data" / "real_run"


@pytest.fixture(scope="module")
def real():
    traj = open_trajectory(DATA / "trajectory.nc")
    series = open_series(DATA / "global.nc")
    loc = RunAnalysis().compute(traj, series)
    yield traj, series, loc
    traj.close()
    series.close()


def test_band_detection_is_stable_once_formed(real):
    """The X's bands are found at the end; the dominant one is formed from ~3 % and tracked smoothly.

    Measured on this copy (0.5 % axial strain between frames): band B formed at 2.8 %,
    median change of inclination 1.3 deg per frame, at most 3.6 deg after 8 %, widths
    5-11 mean diameters; band A (the weaker arm) forms only at the end. Independent Hough
    searches at every frame of the full run change by up to 19 deg (95 %: 8.9 deg).
    """
    _, _, loc = real
    assert loc.sizes["band"] == 2
    assert np.all(loc.band_formed.values[-1] == 1)
    longest = loc.band.values[np.argmax(loc.band_formed.values.sum(axis=0))]
    formed = loc.band_formed.sel(band=longest).values == 1
    eps = loc.axial_strain.values
    assert formed.sum() >= 20 and eps[formed][0] < 0.04
    incl = loc.band_inclination.sel(band=longest).values
    steps = np.abs(np.diff(incl[formed]))
    assert np.median(steps) < 3.0, incl[formed]
    late = formed & (eps >= 0.08)
    assert np.max(np.abs(np.diff(incl[late]))) < 5.0, incl[late]
    width = loc.band_width_d.sel(band=longest).values[formed]
    assert np.all((width > 4.0) & (width < 12.0)), width


def test_one_specimen_region_for_global_and_local_values(real):
    traj, series, loc = real
    static = read_static(traj)
    exact_frames = np.flatnonzero(np.isfinite(loc.e_exact.values))
    assert exact_frames.size >= 3
    for k in exact_frames[[0, exact_frames.size // 2, -1]]:
        fr = read_frame(traj, int(k))
        polys = [p[np.all(np.isfinite(p), axis=1)] for p in loc.mask_vertices.values[k]]
        particles = particle_polygons(static["local_vertices"], static["n_vertices"],
                                      static["shape_index"], fr.positions, fr.angles)
        e_ref, es_ref, er_ref = shapely_void_ratios(particles, fr.boundary, polys)
        # global.nc's void_ratio (its function, here on the stored frame) and local.nc's e
        # against shapely's union of all particles on the same outline; the pairwise
        # overlaps miss the few triple overlaps of a real packing: 6e-8 in e measured
        vs = outline_solid_area(static, fr)
        assert (shapely.Polygon(fr.boundary).area - vs) / vs == pytest.approx(e_ref, abs=1e-6)
        assert float(loc.e_exact[k]) == pytest.approx(e_ref, abs=1e-6)
        assert abs(float(loc.e[k]) - e_ref) < 2e-3            # raster, 32 px / diameter
        # in the band a triple overlap of 1.1e-10 m^2 (frame 20) gives 1.06e-6 in e_s
        assert float(loc.e_s_exact[k]) == pytest.approx(es_ref, abs=2e-6)
        assert float(loc.e_r_exact[k]) == pytest.approx(er_ref, abs=1e-6)
        assert abs(float(loc.e_s[k]) - es_ref) < 3.5e-3
        # eq. (4) holds on the real frame for the independently checked values
        a = float(loc.alpha_exact[k])
        assert a * es_ref + (1 - a) * er_ref == pytest.approx(e_ref, abs=2e-6)
    # the old direct void ratio counts the particle area outside the outline as solid
    diff = loc.e_exact.values[exact_frames] - series["void_ratio_direct"].values[exact_frames]
    assert np.all((diff > 0.01) & (diff < 0.04)), diff


def test_the_band_dilates_beyond_the_specimen(real):
    _, _, loc = real
    e_s, e, e_r = loc.e_s.values, loc.e.values, loc.e_r.values
    # before localisation band and remainder are alike; at the end the band is looser
    assert abs(e_s[0] - e_r[0]) < 0.02
    assert e_s[-1] - e[-1] > 0.03 and e[-1] > e_r[-1]
    assert np.all(np.diff(loc.gamma_s.values) > -1e-3) and loc.gamma_s.values[-1] > 0.5
    assert 0.05 < float(loc.alpha_reference) < 0.5
    assert np.all(loc.n_particles_s.values >= 150)
