from pathlib import Path

import numpy as np
import pytest

from dembench.loading import BiaxialTest
from dembench.specimen import Specimen

DATA = Path(__file__).resolve().parents[2] / "data"


@pytest.fixture(scope="module")
def specimen():
    """The shipped specimen: 1500 pentagons consolidated at 100 kPa."""
    return Specimen.load(DATA / "specimen_1500_delta0.nc")


def test_shipped_specimen_state(specimen):
    assert specimen.n == 1500
    assert specimen.attrs["sigma0"] == 1e5 and specimen.attrs["converged"] == 1
    for side in ("bottom", "right", "top", "left"):
        assert specimen.attrs[f"stress_{side}"] == pytest.approx(1e5, rel=0.01)
    assert 0.12 < specimen.void_ratio < 0.22


def test_love_weber_matches_the_boundary_in_the_quasi_static_initial_state(specimen):
    """The consolidated specimen, now held by platens and the membrane."""
    bt = BiaxialTest(specimen, sigma3=1e5, inertial_number=1e-3)
    s1, s3 = bt.boundary_stresses()
    lw = bt.love_weber_stress()
    assert s3 == pytest.approx(1e5, rel=1e-9)
    assert lw[0, 0] == pytest.approx(s3, rel=0.03)
    assert lw[1, 1] == pytest.approx(s1, rel=0.03)


@pytest.mark.parametrize("lateral", ["membrane", "walls"])
def test_love_weber_equals_boundary_virial_plus_inertia_while_shearing(specimen, lateral):
    """sigma_LW = sigma_boundary + (1/A) sum_p F_p (x) x_p exactly, at any instant."""
    bt = BiaxialTest(specimen, sigma3=1e5, inertial_number=1e-3, lateral=lateral)
    bt.run(800)
    sim = bt.sim
    lw = bt.love_weber_stress()
    inertial = np.einsum("ci,cj->ij", sim.force, sim.pos) / bt.specimen_area()
    expected = bt.boundary_stress_tensor() + 0.5 * (inertial + inertial.T)
    np.testing.assert_allclose(np.diag(lw), np.diag(expected), rtol=1e-8)
    f = bt.frame()
    assert f["axial_strain"] > 0 and f["boundary"].shape[1] == 2
    assert f["specimen_area"] == pytest.approx(bt.specimen_area())


def test_rigid_side_walls_baseline(specimen):
    bt = BiaxialTest(specimen, sigma3=1e5, inertial_number=1e-3, lateral="walls")
    bt.run(2000)
    assert bt.axial_strain > 0
    assert np.isfinite(bt.boundary_stresses()).all()


def test_quasi_static_default_and_strain_target(specimen):
    bt = BiaxialTest(specimen)
    assert bt.inertial_number == pytest.approx(1e-3)
    n = bt.steps_for_strain(0.001)
    bt.run(n)
    assert bt.axial_strain == pytest.approx(0.001, rel=0.01)


@pytest.mark.parametrize("kw, match", [
    (dict(sigma3=-1.0), "sigma3"),
    (dict(friction=-0.2), "friction"),
    (dict(platen_friction=-0.2), "platen_friction"),
    (dict(strain_rate=1e9), "inertial number"),
    (dict(inertial_number=0.5), "inertial_number"),
    (dict(lateral="rubber"), "lateral"),
])
def test_bad_biaxial_parameters(specimen, kw, match):
    with pytest.raises(ValueError, match=match):
        BiaxialTest(specimen, **kw)
