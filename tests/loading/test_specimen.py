from pathlib import Path

import numpy as np
import pytest

from dembench.engine import ContactLaw, Scene, Simulation
from dembench.geometry import ShapeTable
from dembench.specimen import (Specimen, consolidate, consolidate_to_void_ratio,
                               initial_void_ratio, orientation_of, pentagon_shape_table,
                               pluviate, rotate, trim, trim_at_bedding)
from dembench.geometry import nearest_angle


@pytest.fixture(scope="module")
def deposit():
    return pluviate(120, seed=4, settle_tolerance=1e-2)


@pytest.mark.heavy
def test_pluviation_deposits_everything_inside_the_container(deposit):
    x0, y0, x1, y1 = deposit.box
    assert deposit.n == 120
    assert np.all((deposit.positions[:, 0] > x0) & (deposit.positions[:, 0] < x1))
    assert np.all(deposit.positions[:, 1] > y0)
    assert 0.1 < deposit.void_ratio < 0.6


@pytest.mark.heavy
def test_rotation_turns_the_bedding_by_delta(deposit):
    base, a0 = deposit.orientation_fabric()
    for delta in (15.0, 60.0, 90.0, 170.0, 200.0):
        angle, a = rotate(deposit, delta).orientation_fabric()
        diff = (angle - base - delta + 90.0) % 180.0 - 90.0
        assert abs(diff) < 1e-9
        assert a == pytest.approx(a0)


def test_fabric_direction_of_aligned_shapes():
    shapes = pentagon_shape_table(8, aspect_ratio=1.6, rng=np.random.default_rng(0))
    idx = np.arange(400) % 8
    angles = np.radians(37.0) + np.radians(5.0) * np.random.default_rng(1).standard_normal(400)
    angle, a = orientation_of(shapes, idx, angles)
    # the irregular pentagons' long axes scatter by ~2 deg about their body x axes:
    # measured 0.32 deg, margin 3x
    assert angle == pytest.approx(37.0, abs=1.0)
    # a Gaussian scatter s of the axes gives (f1 - f2) / (f1 + f2) = exp(-2 s^2):
    # measured 9.2e-4 from it, margin 3x
    assert a == pytest.approx(np.exp(-2.0 * np.radians(5.0) ** 2), abs=2.8e-3)


def test_fabric_of_rectangles_matches_a_naive_reference():
    """Rectangles' long axes are their body x axes: the fabric is that of the angles."""
    rects = ShapeTable.from_polygons([np.array([[-h, -1], [h, -1], [h, 1], [-h, 1]]) * 0.5e-3
                                      for h in (1.5, 2.0, 3.0)])
    angles = 0.4 + 0.3 * np.random.default_rng(2).uniform(0.0, np.pi, 300)
    n = np.column_stack([np.cos(angles), np.sin(angles)])
    w, v = np.linalg.eigh(n.T @ n / len(n))
    angle, a = orientation_of(rects, np.arange(300) % 3, angles)
    assert angle == pytest.approx(np.degrees(np.arctan2(v[1, 1], v[0, 1])) % 180.0, abs=1e-9)
    assert a == pytest.approx((w[1] - w[0]) / (w[1] + w[0]), abs=1e-12)


@pytest.mark.heavy
def test_trim_keeps_count_and_aspect(deposit):
    cut = trim(deposit, 50, 2.2)
    assert cut.n == 50
    x0, y0, x1, y1 = cut.box
    assert (y1 - y0) / (x1 - x0) == pytest.approx(2.2)
    assert len(np.unique(cut.positions, axis=0)) == 50
    with pytest.raises(ValueError, match=r"n_particles = 500: allowed range integers in \[10, 120\]"):
        trim(deposit, 500)


def _bedded_assembly(n_side=30, spacing=1.2e-3, seed=0):
    """A lattice of elongated pentagons whose bedding turns across the assembly (no contacts needed)."""
    rng = np.random.default_rng(seed)
    shapes = pentagon_shape_table(16, aspect_ratio=1.5, rng=rng)
    i, j = np.meshgrid(np.arange(n_side), np.arange(n_side))
    pos = spacing * np.column_stack([i.ravel(), j.ravel()]).astype(float)
    # long axes tilted by 6 deg at the centre, less outwards: the centre's bedding is not the whole's
    r2 = np.sum((pos - pos.mean(axis=0)) ** 2, axis=1) / (0.3 * n_side * spacing) ** 2
    tilt = np.radians(6.0) * np.exp(-0.5 * r2)
    angles = tilt + np.radians(8.0) * rng.standard_normal(len(pos))
    # each shape's long axis is its body x axis to ~2 deg: take it out so the angle is the axis
    axes = np.array([orientation_of(shapes, [k], [0.0])[0] for k in range(16)])
    idx = np.arange(len(pos)) % 16
    angles = angles - np.radians(axes[idx])
    box = np.array([-spacing, -spacing, n_side * spacing, n_side * spacing])
    return Specimen(shapes, idx, pos, angles, np.full(len(pos), 2650.0), box, {})


@pytest.mark.parametrize("delta", [0.0, 30.0, 90.0, 135.0])
def test_trim_at_bedding_takes_the_smallest_correction_that_aligns_the_fabric(delta):
    dep = _bedded_assembly()
    n, tol, res = 120, 0.25, 0.25

    def direction(turn):        # naive reference: turn, trim, measure
        return nearest_angle(trim(rotate(dep, turn), n, 2.2).orientation_fabric()[0], delta)

    assert abs(direction(delta) - delta) > 1.0          # the plain cut misses: a case to fix
    cut = trim_at_bedding(dep, delta, n, 2.2, max_correction=10.0, resolution=res,
                          tolerance=tol)
    c = cut.attrs["bedding_correction"]
    assert cut.attrs["delta"] == delta % 180.0
    np.testing.assert_array_equal(cut.positions, trim(rotate(dep, delta + c), n, 2.2).positions)
    assert abs(nearest_angle(cut.orientation_fabric()[0], delta) - delta) <= tol
    # no smaller correction on the grid aligns it
    smaller = [res * k for k in range(-40, 41) if abs(res * k) < abs(c)]
    assert all(abs(direction(delta + s) - delta) > tol for s in smaller)


def test_trim_at_bedding_keeps_the_nearest_when_nothing_aligns_and_checks_its_arguments():
    dep = _bedded_assembly()
    # a correction range too short to reach the tolerance: the nearest direction is kept
    cut = trim_at_bedding(dep, 30.0, 120, max_correction=0.5, resolution=0.25, tolerance=0.01)
    grid = (-0.5, -0.25, 0.0, 0.25, 0.5)
    misses = [abs(nearest_angle(trim(rotate(dep, 30.0 + c), 120).orientation_fabric()[0], 30.0)
                  - 30.0) for c in grid]
    assert min(misses) > 0.01
    assert cut.attrs["bedding_correction"] == grid[int(np.argmin(misses))]
    with pytest.raises(ValueError, match=r"resolution = 0.0: allowed range \(0, inf\)"):
        trim_at_bedding(dep, 30.0, 120, resolution=0.0)
    with pytest.raises(ValueError, match=r"max_correction = -1.0: allowed range \[0, inf\)"):
        trim_at_bedding(dep, 30.0, 120, max_correction=-1.0)


@pytest.mark.heavy
def test_consolidation_reaches_sigma0_and_save_load_round_trip(deposit, tmp_path):
    sp = consolidate(trim(deposit, 60, 2.2), 1e5, 0.1, tolerance=0.01)
    assert sp.attrs["converged"] == 1
    # the stresses again, by a fresh engine at the final state (frictionless walls: their
    # forces follow from the positions alone), within the requested tolerance (2.4e-4 seen)
    sim = Simulation(Scene(sp.particles(), ContactLaw(sp.attrs["normal_stiffness"]),
                           sp.walls(friction=0.0), []))
    x0, y0, x1, y1 = sp.box
    for side, length in (("bottom", x1 - x0), ("right", y1 - y0), ("top", x1 - x0),
                         ("left", y1 - y0)):
        stress = abs(sim.wall_force(side) @ sim.walls.normal[sim.walls.index(side)]) / length
        assert sp.attrs[f"stress_{side}"] == pytest.approx(stress, rel=1e-12)
        assert stress == pytest.approx(1e5, rel=0.01)
    sp.save(tmp_path / "s.nc")
    back = Specimen.load(tmp_path / "s.nc")
    np.testing.assert_array_equal(back.positions, sp.positions)
    np.testing.assert_array_equal(back.shapes.local_vertices, sp.shapes.local_vertices)
    assert back.void_ratio == sp.void_ratio
    assert back.attrs["sigma0"] == 1e5


@pytest.mark.heavy
def test_consolidation_stops_without_waiting_for_the_rattlers_and_reaches_the_same_state(deposit):
    """Rattlers coast undamped (local damping acts against a force they do not have)."""
    cut = trim(deposit, 60, 2.2)
    skeleton = consolidate(cut, 1e5, 0.1, tolerance=0.01)
    everything = consolidate(cut, 1e5, 0.1, tolerance=0.01, rattlers="included")
    assert (skeleton.attrs["rattlers"], everything.attrs["rattlers"]) == ("excluded", "included")
    assert skeleton.attrs["converged"] == everything.attrs["converged"] == 1
    # measured: 46,000 against 58,000 steps, void ratio 0.23799 against 0.23795, long axes
    # 29.70 against 29.65 deg
    assert skeleton.attrs["consolidation_steps"] < everything.attrs["consolidation_steps"]
    assert skeleton.void_ratio == pytest.approx(everything.void_ratio, abs=1e-3)
    (a0, i0), (a1, i1) = skeleton.orientation_fabric(), everything.orientation_fabric()
    assert abs(a0 - a1) < 0.5 and i0 == pytest.approx(i1, rel=0.02)


@pytest.mark.parametrize("kw, match", [
    (dict(n_particles=5), r"n_particles = 5: allowed range integers in \[10, inf\)"),
    (dict(n_particles=50, friction=-0.1), "friction"),
    (dict(n_particles=50, density=0.0), "density"),
    (dict(n_particles=50, normal_stiffness=-1.0), "normal_stiffness"),
])
def test_bad_pluviation_parameters(kw, match):
    with pytest.raises(ValueError, match=match):
        pluviate(**kw)


@pytest.mark.slow
@pytest.mark.parametrize("delta", [0.0, 30.0, 90.0])
def test_pluviated_bedding_reports_delta_within_1_degree(delta):
    """A 1000-particle deposit, turned to delta: its long-axis fabric points at delta."""
    deposit = pluviate(1000, seed=3, settle_tolerance=1e-3)
    angle, anisotropy = rotate(deposit, delta).orientation_fabric()
    # measured 0.31 deg (NOTES.md: 0.4 deg at N = 1000), margin 3x; anisotropy 0.27
    assert abs((angle - delta + 90.0) % 180.0 - 90.0) < 1.0
    assert anisotropy > 0.2


@pytest.mark.heavy
def test_restrained_consolidation_keeps_the_bedding_that_free_consolidation_turns(deposit):
    # the experiments' short consolidation (conf/experiment: 30000 steps, 5 %, kinetic 1e-3);
    # measured (seed 4, 60 of 120): free +16.0 deg / -23 %, restrained (release at 0.5) +0.25 deg / -3.8 %
    cut = trim(deposit, 60, 2.2)
    kw = dict(tolerance=0.05, kinetic_tolerance=1e-3, max_steps=30000)
    free = consolidate(cut, 1e5, 0.03, **kw)
    held = consolidate(cut, 1e5, 0.03, rotation="restrained", **kw)
    a0, i0 = cut.orientation_fabric()
    assert held.attrs["before_delta"] == pytest.approx(a0) and free.attrs["rotation"] == "free"

    def turn(x):
        return (x - a0 + 90.0) % 180.0 - 90.0

    # the spring stage: the particles turn by a fraction of a degree, the fabric stays
    assert abs(turn(held.attrs["restrained_delta"])) < 0.2
    assert held.attrs["restrained_anisotropy"] == pytest.approx(i0, rel=0.01)
    # released and back at sigma0: the bounds (2 deg, 10 %) hold, the free one's do not
    assert held.attrs["converged"] == 1
    assert abs(turn(held.attrs["delta_measured"])) < 2.0 < abs(turn(free.attrs["delta_measured"]))
    assert abs(held.attrs["anisotropy"] / i0 - 1) < 0.10 < abs(free.attrs["anisotropy"] / i0 - 1)
    assert (held.attrs["delta_measured"], held.attrs["anisotropy"]) == \
        pytest.approx(held.orientation_fabric(), abs=1e-12)
    assert held.attrs["consolidation_steps"] > held.attrs["restrained_steps"] > 0
    with pytest.raises(ValueError, match="rotation = 'locked'"):
        consolidate(cut, rotation="locked")
    with pytest.raises(ValueError, match="restraint_stiffness"):
        consolidate(cut, rotation="restrained", restraint_stiffness=0.0)


@pytest.mark.heavy
def test_restrained_consolidation_to_a_target_void_ratio_searches_the_release_friction(deposit,
                                                                                     tmp_path):
    # measured (seed 4, 60 of 120, the short consolidation, spring stage at friction 0): e0
    # 0.189 / 0.203 / 0.232 / 0.269 at release friction 0 / 0.1 / 0.2 / 0.5
    cut = trim(deposit, 60, 2.2)
    kw = dict(tolerance=0.05, kinetic_tolerance=1e-3, max_steps=30000, rotation="restrained")
    search = dict(void_ratio_tolerance=0.005, friction=0.0, searched="release_friction",
                  release_friction=0.2, checkpoint_dir=tmp_path, **kw)
    sp = consolidate_to_void_ratio(cut, 0.22, 1e5, **search)
    a = sp.attrs
    releases = [float(x) for x in a["trial_frictions"].split(",")]
    assert a["void_ratio_reached"] == 1 and abs(a["initial_void_ratio"] - 0.22) <= 0.005
    assert a["searched_friction"] == "release_friction" and releases[:2] == [0.2, 0.0]
    assert a["consolidation_friction"] == 0.0 and 0.1 < a["release_friction"] < 0.2
    assert a["release_friction"] == releases[-1] and a["rotation"] == "restrained"
    # the chosen trial is that consolidation, reproduced (its trials shared one spring stage)
    again = consolidate(cut, 1e5, 0.0, release_friction=a["release_friction"], **kw)
    np.testing.assert_array_equal(again.positions, sp.positions)
    # called again, the search finds its trials finished in their checkpoints: the same result
    resumed = consolidate_to_void_ratio(cut, 0.22, 1e5, **search)
    np.testing.assert_array_equal(resumed.positions, sp.positions)
    assert resumed.attrs["trial_frictions"] == a["trial_frictions"]
    with pytest.raises(ValueError, match="_spring_stage: made for another specimen"):
        consolidate(trim(deposit, 50, 2.2), 1e5, 0.0, _spring_stage=dict(key=None, held=cut),
                    **kw)
    with pytest.raises(ValueError, match="only a restrained consolidation has a release"):
        consolidate_to_void_ratio(cut, 0.22, searched="release_friction")
    with pytest.raises(ValueError, match="searched = 'spring': allowed"):
        consolidate_to_void_ratio(cut, 0.22, searched="spring")


def test_consolidation_refuses_an_unknown_rattler_mode():
    cut = Specimen.load(Path(__file__).parents[1] / "data" / "specimen_200.nc")
    with pytest.raises(ValueError, match=r"rattlers = 'ignored': allowed values \('excluded', "
                                         r"'included'\)"):
        consolidate(cut, rattlers="ignored")


def test_the_void_ratio_search_places_its_second_trial_by_the_slope(monkeypatch):
    """The search's logic on a model e0(friction), concave as measured (no simulation)."""
    import dembench.specimen as specimen_module

    class Consolidated:
        def __init__(self, f):
            self.attrs = dict(consolidation_steps=1, friction=f)

    def model(f):
        return 0.16 + 0.235 * f - 0.5 * f * f       # 0.160, 0.1785, 0.187 at 0, 0.1, 0.2

    monkeypatch.setattr(specimen_module, "consolidate",
                        lambda sp, sigma0, checkpoint_dir=None, **kw: Consolidated(kw["friction"]))
    seen = set()

    def e0(sp, definition="outline"):
        seen.add(definition)
        return model(sp.attrs["friction"])

    monkeypatch.setattr(specimen_module, "initial_void_ratio", e0)

    def tried(target, first, slope, tolerance=0.002):
        sp = consolidate_to_void_ratio(None, target, friction=first, slope=slope,
                                       void_ratio_tolerance=tolerance)
        return [float(x) for x in sp.attrs["trial_frictions"].split(",")], sp.attrs

    # too loose: the second trial where the slope puts the target, not at friction 0
    fr, a = tried(0.173, 0.2, 0.09)
    assert fr[1] == pytest.approx(0.2 - (model(0.2) - 0.173) / 0.09) and 0.0 not in fr
    assert a["void_ratio_reached"] == 1 and abs(a["initial_void_ratio"] - 0.173) <= 0.002
    assert tried(0.173, 0.2, None)[0][:2] == [0.2, 0.0]        # without a slope: friction 0
    # a guess still too loose brackets from friction 0 next
    fr, a = tried(0.173, 0.2, 1.0)
    assert fr[:3] == [0.2, pytest.approx(0.2 - (model(0.2) - 0.173)), 0.0]
    assert a["void_ratio_reached"] == 1
    # a guess below 0 is friction 0; too dense: above the first, by the slope
    assert tried(0.173, 0.2, 0.01)[0][:2] == [0.2, 0.0]
    fr, a = tried(0.173, 0.02, 0.09)
    assert fr[1] == pytest.approx(0.02 + (0.173 - model(0.02)) / 0.09) and a["void_ratio_reached"]
    with pytest.raises(ValueError, match=r"slope = 0.0: allowed range \(0, inf\)"):
        consolidate_to_void_ratio(None, 0.17, slope=0.0)
    # the definition e0 is on reaches every trial's measurement and the attributes
    seen.clear()
    sp = consolidate_to_void_ratio(None, 0.173, friction=0.2, slope=0.09, definition="interior")
    assert seen == {"interior"} and sp.attrs["void_ratio_definition"] == "interior"
    assert tried(0.173, 0.2, 0.09)[1]["void_ratio_definition"] == "outline"
    with pytest.raises(ValueError, match=r"definition = 'box': allowed values 'outline', 'interior'"):
        consolidate_to_void_ratio(None, 0.17, definition="box")


def test_the_interior_initial_void_ratio_leaves_out_the_surface_voids():
    """The interior definition leaves out the layer of surface voids the membrane outline spans
    (the first frame of a run on either definition: test_faults.py)."""
    sp = Specimen.load(Path(__file__).parents[1] / "data" / "specimen_200.nc")
    outline, interior = initial_void_ratio(sp), initial_void_ratio(sp, "interior")
    assert outline == initial_void_ratio(sp, "outline")
    assert 0.0 < interior < outline - 0.01                 # 200 pentagons: 0.012-0.035 apart
    with pytest.raises(ValueError, match=r"definition = 'direct': allowed values "
                                         r"'outline', 'interior'"):
        initial_void_ratio(sp, "direct")


@pytest.mark.heavy
def test_consolidation_to_a_target_void_ratio_searches_the_friction(deposit, tmp_path):
    # measured (seed 4, 60 of 120, the short consolidation): e0 0.185 / 0.200 / 0.209 / 0.241 /
    # 0.320 at friction 0 / 0.03 / 0.1 / 0.3 / 1
    cut = trim(deposit, 60, 2.2)
    kw = dict(tolerance=0.05, kinetic_tolerance=1e-3, max_steps=30000)
    sp = consolidate_to_void_ratio(cut, 0.23, 1e5, void_ratio_tolerance=0.005, **kw)
    a = sp.attrs
    frictions = [float(x) for x in a["trial_frictions"].split(",")]
    assert a["void_ratio_reached"] == 1 and abs(a["initial_void_ratio"] - 0.23) <= 0.005
    assert initial_void_ratio(sp) == a["initial_void_ratio"]
    assert 0.1 < a["consolidation_friction"] < 0.3          # between the measured neighbours
    assert a["consolidation_friction"] == frictions[-1]
    assert frictions[0] == 0.03 and 2 <= len(frictions) <= 8
    assert float(a["trial_void_ratios"].split(",")[-1]) == a["initial_void_ratio"]
    sp.save(tmp_path / "searched.nc")                       # the experiments cache it so
    assert Specimen.load(tmp_path / "searched.nc").attrs["trial_frictions"] == a["trial_frictions"]
    # every trial is a consolidation of the same specimen: the chosen one is reproduced
    again = consolidate(cut, 1e5, a["consolidation_friction"], **kw)
    np.testing.assert_array_equal(again.positions, sp.positions)
    with pytest.raises(ValueError, match=r"target = 0.1: below the densest state .* friction 0"):
        consolidate_to_void_ratio(cut, 0.1, 1e5, **kw)
    with pytest.raises(ValueError, match=r"above e0 = 0\.2\d+ at max_friction = 0.1"):
        consolidate_to_void_ratio(cut, 0.5, 1e5, max_friction=0.1, **kw)
    # or the nearest, the densest (friction 0) and the loosest (max_friction) state
    for target, kw_more, f in ((0.1, {}, 0.0), (0.5, dict(max_friction=0.1), 0.1)):
        near = consolidate_to_void_ratio(cut, target, 1e5, out_of_reach="nearest", **kw_more, **kw)
        assert near.attrs["void_ratio_reached"] == 0 and near.attrs["consolidation_friction"] == f
    with pytest.raises(ValueError, match="out_of_reach = 'clip': allowed 'raise' or 'nearest'"):
        consolidate_to_void_ratio(cut, 0.2, out_of_reach="clip")
    short = consolidate_to_void_ratio(cut, 0.3, 1e5, max_trials=1, **kw)
    assert short.attrs["void_ratio_reached"] == 0 and short.attrs["trial_frictions"] == "0.03"
    for bad, match in (({"target": 0.0}, "target = 0.0"), ({"void_ratio_tolerance": -1.0}, "void_ratio_tolerance"),
                       ({"max_trials": 0}, "max_trials = 0"),
                       ({"friction": 0.2, "max_friction": 0.2}, r"max_friction = 0.2: allowed range \(0.2, inf\)")):
        with pytest.raises(ValueError, match=match):
            consolidate_to_void_ratio(cut, **dict(dict(target=0.2), **bad))
