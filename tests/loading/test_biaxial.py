from pathlib import Path

import numpy as np
import pytest
import shapely

from dembench.engine import ContactLaw, MembranePressure, Scene, Simulation
from dembench.loading import BiaxialTest
from dembench.presets import BIAXIAL_BEFORE_PRESETS
from dembench.specimen import Specimen
from references import particle_polygons

DATA = Path(__file__).resolve().parents[2] / "data"
# The settings these tests' measured values and tolerances were recorded with: BiaxialTest's
# BiaxialTest's defaults when these tests were recorded
RECORDED = BIAXIAL_BEFORE_PRESETS


@pytest.fixture(scope="module")
def specimen():
    """The shipped specimen: 1500 pentagons consolidated at 100 kPa."""
    return Specimen.load(DATA / "specimen_1500_delta0.nc")


@pytest.mark.heavy
def test_shipped_specimen_state(specimen):
    assert specimen.n == 1500
    assert specimen.attrs["sigma0"] == 1e5 and specimen.attrs["converged"] == 1
    # the wall stresses again, by a fresh engine at the stored state: the walls are
    # frictionless, so their forces follow from the positions alone
    sim = Simulation(Scene(specimen.particles(), ContactLaw(specimen.attrs["normal_stiffness"]),
                           specimen.walls(friction=0.0), []))
    x0, y0, x1, y1 = specimen.box
    for side, length in (("bottom", x1 - x0), ("right", y1 - y0), ("top", x1 - x0),
                         ("left", y1 - y0)):
        force = sim.wall_force(side) @ sim.walls.normal[sim.walls.index(side)]
        assert specimen.attrs[f"stress_{side}"] == pytest.approx(abs(force) / length, rel=1e-12)
        assert abs(force) / length == pytest.approx(1e5, rel=1.7e-3)   # 5.6e-4, margin 3x
    # inside, the Love-Weber stress of the contacts (normal forces only: the friction
    # history is not stored) is isotropic at sigma0: measured 8.3e-4 on the diagonal,
    # 6.6e-3 off it, margins 3x
    c = sim.contacts()
    pos = sim.state.positions
    lever = np.where((c["contact_j"] >= 0)[:, None], pos[c["contact_j"]] - pos[c["contact_i"]],
                     c["contact_point"] - pos[c["contact_i"]])
    lw = np.einsum("ci,cj->ij", c["contact_force"], lever) / ((x1 - x0) * (y1 - y0))
    np.testing.assert_allclose(np.diag(lw), 1e5, rtol=2.5e-3)
    assert np.abs(lw[[0, 1], [1, 0]]).max() < 0.02 * 1e5
    # the void ratio stated in conf/specimen/shipped.yaml, 0.158, from shapely's areas of
    # the box and the particles (measured 0.15788)
    polygons = particle_polygons(specimen.shapes.local_vertices, specimen.shapes.n_vertices,
                                 specimen.shape_index, specimen.positions, specimen.angles)
    e = shapely.box(x0, y0, x1, y1).area / sum(p.area for p in polygons) - 1.0
    assert e == pytest.approx(0.158, abs=5e-4)
    assert specimen.void_ratio == pytest.approx(e, rel=1e-12)
    # it counts the contact overlaps twice (Specimen.solid_area); without them e = 0.1599
    union = shapely.union_all(polygons).area
    assert shapely.box(x0, y0, x1, y1).area / union - 1.0 == pytest.approx(0.1599, abs=5e-4)


def test_love_weber_matches_the_boundary_in_the_quasi_static_initial_state(specimen):
    """The consolidated specimen, now held by platens and the membrane."""
    bt = BiaxialTest(specimen, sigma3=1e5, **RECORDED)
    s1, s3 = bt.boundary_stresses()
    lw, boundary = bt.love_weber_stress(), bt.boundary_stress_tensor()
    assert s3 == pytest.approx(1e5, rel=1e-9)
    # the membrane replaces the consolidation walls, so the particles are not quite in
    # equilibrium: measured 1.03 % (xx), 0.29 % (yy), 4.1e-3 s3 off the diagonal, margins 3x
    assert lw[0, 0] == pytest.approx(s3, rel=0.03)
    assert lw[1, 1] == pytest.approx(s1, rel=0.01)
    assert np.abs((lw - boundary)[[0, 1], [1, 0]]).max() < 0.013 * s3
    # the boundary's virial against the plain force / length measures: 1.0e-3, 1.8e-4
    assert boundary[0, 0] == pytest.approx(s3, rel=3e-3)
    assert boundary[1, 1] == pytest.approx(s1, rel=6e-4)


@pytest.mark.parametrize("lateral", ["membrane", "walls"])
def test_love_weber_equals_boundary_virial_plus_inertia_while_shearing(specimen, lateral):
    """sigma_LW = sigma_boundary + (1/A) sum_p F_p (x) x_p exactly, at any instant."""
    bt = BiaxialTest(specimen, sigma3=1e5, lateral=lateral, **RECORDED)
    bt.run(800)
    sim = bt.sim
    lw = bt.love_weber_stress()
    area = shapely.Polygon(bt.outline()).area
    inertial = np.einsum("ci,cj->ij", sim.state.forces, sim.state.positions) / area
    # the skew part of sigma_LW is the net torque on the particles: sum_p T_p / A
    skew = 0.5 * sim.state.torques.sum() / area * np.array([[0.0, 1.0], [-1.0, 0.0]])
    expected = bt.boundary_stress_tensor() + 0.5 * (inertial + inertial.T) + skew
    # all four components; round-off only (measured 2e-15 of the largest)
    np.testing.assert_allclose(lw, expected, rtol=0, atol=1e-14 * np.abs(lw).max())
    assert np.abs(inertial).max() > 0.01 * np.abs(lw).max()      # 6-10 %: the test sees inertia
    f = bt.frame()
    assert f.axial_strain > 0 and f.boundary.shape[1] == 2
    assert f.specimen_area == pytest.approx(shapely.Polygon(f.boundary).area, rel=1e-12)


def test_the_membrane_holds_sigma3_and_the_platens_friction_adds_to_it(specimen):
    """The pressure's virial over an outline closed by horizontal platens is p times its area."""
    rough = BiaxialTest(specimen, sigma3=1e5, **RECORDED)
    smooth = BiaxialTest(specimen, sigma3=1e5, **dict(RECORDED, platen_friction=0.0))
    for bt in (rough, smooth):
        bt.run(1500)
        membrane = bt.membrane_stress_tensor()
        # every load acts on a particle (the end strips' at their vertices): exact, and the
        # two sides balance, no net sideways push (before: -0.10 % and ~0.4-1 % of p H)
        assert membrane[0, 0] == pytest.approx(1e5, rel=1e-12)
        force = bt.sim.effect(MembranePressure).force
        assert abs(force[:, 0].sum()) < 1e-12 * 1e5 * bt.height
        platens = bt.boundary_stress_tensor() - membrane
        assert platens[0, 0] == pytest.approx(0.0, abs=1e-9 * 1e5) if bt is smooth \
            else abs(platens[0, 0]) > 1e-4 * 1e5
    walls = BiaxialTest(specimen, sigma3=1e5, lateral="walls", **RECORDED)
    assert walls.membrane_stress_tensor() is None and walls.frame().membrane_stress is None


def test_rigid_side_walls_baseline(specimen):
    bt = BiaxialTest(specimen, sigma3=1e5, lateral="walls", **RECORDED)
    bt.run(2000)
    # on the platens' linear ramp over 2e-3 strain: strain = (rate dt n)^2 / (4 * 2e-3)
    ramp = (bt.strain_rate * bt.sim.dt * 2000) ** 2 / (4 * 2e-3)
    assert bt.axial_strain == pytest.approx(ramp, rel=3.2e-4)   # 1.04e-4, margin 3x
    s1, s3 = bt.boundary_stresses()
    assert s3 == pytest.approx(1e5, rel=0.085)                 # servo lag: 2.8 %, margin 3x
    assert s1 > s3


@pytest.mark.heavy
def test_quasi_static_inertial_number_and_strain_target(specimen):
    bt = BiaxialTest(specimen, **RECORDED)
    n = bt.steps_for_strain(0.001)
    bt.run(n)
    # measured 1.3e-4; bound: the strain of one step there, 5.5e-4 of the target
    assert bt.axial_strain == pytest.approx(0.001, rel=6e-4)
    # the inertial number asked for, 1e-3 at sigma3 = 100 kPa, from the platens' motion: on
    # the linear ramp over 2e-3 strain, strain = (rate dt n)^2 / (4 * 2e-3); measured
    # 2.1e-5, margin 6x (the ramp's step count is rounded up: up to 1e-4)
    rate = 2.0 * np.sqrt(2e-3 * bt.axial_strain) / (n * bt.sim.dt)
    d = np.mean(np.sqrt(4.0 * specimen.shapes.area[specimen.shape_index] / np.pi))
    rho = np.mean(specimen.density)
    assert rate * d * np.sqrt(rho / 1e5) == pytest.approx(1e-3, rel=1.3e-4)


@pytest.mark.parametrize("kw, match", [
    (dict(sigma3=-1.0), "sigma3"),
    (dict(friction=-0.2), "friction"),
    (dict(platen_friction=-0.2), "platen_friction"),
    (dict(strain_rate=1e9), "inertial number"),
    (dict(inertial_number=0.5), "inertial_number"),
    (dict(strain_rate=1.0, inertial_number=1e-3), "give one of them"),
    (dict(lateral="rubber"), "lateral"),
    (dict(perturbation=0.5), "perturbation"),
    (dict(perturbation_seed=-1), "perturbation_seed"),
])
def test_bad_biaxial_parameters(specimen, kw, match):
    with pytest.raises(ValueError, match=match):
        BiaxialTest(specimen, **kw)


def test_the_defaults_are_the_main_jobs_fast_preset(specimen):
    """``BiaxialTest(specimen)`` runs the main job's settings (dembench.presets)."""
    bt = BiaxialTest(specimen)
    # strain rate 1.25/s with density scaling 100: I = 2e-3 on 1 mm pentagons at 100 kPa
    assert bt.strain_rate == 1.25 and bt.inertial_number == pytest.approx(2.04e-3, rel=1e-3)
    sim = bt.sim
    assert (sim.safety_factor, sim.density_scaling) == (0.7, 100.0)
    assert sim.dt == 0.7 * sim.critical_dt and bt.sigma3 == 1e5 and bt.lateral == "membrane"
    mu = sim.effect("ContactFriction").effect
    assert (mu.coefficient, mu.stiffness_ratio, mu.wall_coefficient) == (0.577, 0.5, 0.176)
    assert sim.effect("ContactDamping").effect.restitution == 0.2
    assert sim.effect("LocalDamping") is None
    # the stiffness is the specimen's, the one it is in equilibrium with
    assert sim.kn == specimen.attrs["normal_stiffness"]


def test_a_perturbed_replicate_starts_with_small_seeded_velocities(specimen):
    plain = BiaxialTest(specimen)
    assert not plain.sim.state.velocities.any()
    runs = [BiaxialTest(specimen, perturbation=1e-3, perturbation_seed=seed) for seed in (1, 1, 2)]
    v = [t.sim.state.velocities for t in runs]
    np.testing.assert_array_equal(v[0], v[1])
    assert not np.array_equal(v[0], v[2])
    # rms per component of 3000 normal draws: within 4 standard errors (sd/sqrt(2n))
    rms = np.sqrt(np.mean(v[2] ** 2)) / (1e-3 * plain.platen_speed)
    assert abs(rms - 1.0) < 4 / np.sqrt(2 * v[2].size)
    assert not runs[0].sim.state.spins.any()
    np.testing.assert_array_equal(runs[0].sim.state.positions, plain.sim.state.positions)
