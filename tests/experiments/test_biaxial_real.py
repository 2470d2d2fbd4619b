"""The physics of a real biaxial run, read from run_experiment's own output (global.nc).

200 consolidated pentagons (tests/data/specimen_200.nc), sigma3 = 100 kPa, sheared to
3 % axial strain at 2 /s (inertial number 3.3e-3), about 12 000 steps. The bounds are
those stated in docs/runs.md ("What a run's measures are accurate to"); the numbers
measured on this run at the commit that wrote the test are in the comments.
"""

import numpy as np
import pytest

import biaxial
from small_runs import small_cfg
from dembench.io import open_series

SIGMA3 = 1e5


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    cfg = small_cfg(final_axial_strain=0.03, n_frames=15, checkpoint_every=5)
    cfg.loading.axial_strain_rate = 2.0
    out = tmp_path_factory.mktemp("real")
    summary = biaxial.run_experiment(cfg, out)
    with open_series(out / "global.nc") as gs:
        series = {k: gs[k].values for k in gs.data_vars}
    return cfg, summary, series


def test_stress_ratio_rises_from_isotropic_to_a_peak_then_softens(run):
    _, _, s = run
    ratio, ea = s["stress_ratio"], s["axial_strain"]
    k = int(np.argmax(ratio))
    assert abs(ratio[0] - 1.0) < 0.15                 # consolidated isotropically (1.07)
    # dense: peak 4.11 at 1.51 %. The run is deterministic; 10 % allows a legitimate change
    # of numerics (time step, outline update), a larger shift is a change of the physics.
    assert abs(ratio[k] / 4.11 - 1.0) < 0.10
    assert 0.010 < ea[k] < 0.020
    assert np.all(np.diff(ratio[:k + 1]) > 0)         # a rise, frame by frame, to the peak
    assert ratio[k + 1:].min() < 0.95 * ratio[k]      # then softening (to 3.11)
    # dense sand: contraction first (1.7 %), then dilation past the initial volume (-0.65 %)
    ev = s["volumetric_strain"]
    assert ev[:k].max() > 0.005 and ev[-1] < 0.0


def test_membrane_holds_sigma3(run):
    """The membrane's lateral resultant is sigma3 times the height at every frame (to rounding);
    the particles' own lateral stress differs from it by the platens' end restraint only,
    |sigma3_virial - sigma3| <= platen_friction * sigma1 * W / H, plus inertia."""
    cfg, _, s = run
    np.testing.assert_allclose(s["sigma3_boundary"], SIGMA3, rtol=1e-9)
    restraint = cfg.material.platen_friction * s["sigma1_boundary"] \
        * s["specimen_width"] / s["specimen_height"]
    excess = np.abs(s["sigma3_boundary_virial"] - SIGMA3)
    # measured: up to 0.73 of the restraint bound (frame 1) (0.19 sigma3); inertia allowance 0.05 sigma3
    assert np.all(excess <= restraint + 0.05 * SIGMA3)
    assert abs(np.mean(s["sigma3_love_weber_all"][1:]) / SIGMA3 - 1.0) < 0.15  # measured 0.068


def test_love_weber_matches_the_boundary_stress_within_the_inertia_bound(run):
    """Love-Weber of all forces on the particles minus the boundary's virial is their inertia:
    it scatters frame to frame (4.5 % rms at I = 3.3e-3) and averages out over the run.
    Bounds: about 3 x the measured values."""
    _, _, s = run
    for k in ("1", "3"):
        lw, virial = s[f"sigma{k}_love_weber_all"][1:], s[f"sigma{k}_boundary_virial"][1:]
        rel = (lw - virial) / virial
        assert abs(np.mean(rel)) < 0.03, k            # measured -0.011 and -0.002
        assert np.sqrt(np.mean(rel ** 2)) < 0.13, k   # measured 0.045 and 0.044
    assert np.all(s["inertia_residual"] < 0.4)        # measured at most 0.13


def test_energy_balance(run):
    """Stored + dissipated = work done by the platens and the membrane, to the integrator's error."""
    _, _, s = run
    err = s["energy_balance_relative"]
    assert np.all(np.isfinite(err))
    assert np.max(np.abs(err)) < 4e-4                 # measured 1.36e-4
    # and the bookkeeping is not trivially zero: the platens did work that was stored
    assert s["boundary_work"][-1] > 0.5 * s["elastic_energy"][-1] > 0
