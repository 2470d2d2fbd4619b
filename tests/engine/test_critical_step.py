"""The critical time step bounds the highest frequency of the contact network.

critical_time_step() takes, per particle, the larger of a single-contact bound
and a bound from its current contacts (kernels.network_stiffness). Checked here
against the exact highest frequency of a frictionless packing, from its
Hessian by finite differences of the contact forces, and end to end: at 0.9 x
the critical step a frictional packing runs without chatter, a step made too
long on purpose is stopped by the check with an error naming the particle, and
contact damping shortens the step by the leapfrog's factor.
"""
import numpy as np
import pytest

from dembench.engine import (ContactDamping, ContactLaw, InstabilityError, LineWall, Particles, Scene,
                             Simulation, Trigger)
from dembench.validation.observers import Chatter
from dembench.validation.scenes import ServoPacking
from dembench.validation.standard import KN, SIZE


@pytest.fixture(scope="module")
def packing():
    """A servo packing of 36 pentagons at k_n / sigma0 = 1e4, brought to rest."""
    servo = ServoPacking(36, KN / 1e4, KN, check_every=200)
    sim, triggers = servo.make(False)
    sim.run(3000, triggers=triggers)
    return sim


def _frictionless_copy(sim):
    """The same particles and walls (where the servo left them), no effects."""
    p = sim.scene.particles
    particles = Particles(p.shapes, p.shape_index, sim.state.positions, sim.state.angles,
                          density=p.density)
    walls = [w.moved_to(p) for w, p in zip(sim.walls.walls, sim.walls.point)]
    return Simulation(Scene(particles, ContactLaw(sim.kn), walls, []))


def _hessian_omega2(sim, eps=1e-9):
    """Largest eigenvalue of M^-1 H, H = -dF/du by central differences, 1/s^2."""
    n = sim.n
    q0 = np.column_stack([sim.state.positions, sim.state.angles]).ravel()

    def forces(q):
        q = q.reshape(n, 3)
        sim.state.positions[:] = q[:, :2]
        sim.state.angles[:] = q[:, 2]
        sim.update_geometry()
        sim.evaluate_forces()
        return np.column_stack([sim.state.forces, sim.state.torques]).ravel()

    scale = np.tile([1.0, 1.0, 1.0 / SIZE], n) * SIZE * eps
    h = np.empty((3 * n, 3 * n))
    for k in range(3 * n):
        dq = np.zeros(3 * n)
        dq[k] = scale[k]
        h[:, k] = -(forces(q0 + dq) - forces(q0 - dq)) / (2.0 * scale[k])
    forces(q0)
    h = 0.5 * (h + h.T)
    b = sim.bodies
    minv = np.column_stack([b.inv_mass, b.inv_mass, b.inv_inertia]).ravel()
    s = np.sqrt(minv)
    return float(np.linalg.eigvalsh(s[:, None] * h * s[None, :])[-1])


def test_network_bound_covers_the_exact_highest_frequency(packing):
    sim = _frictionless_copy(packing)
    assert sim.coordination_number() > 2.5
    exact = _hessian_omega2(sim)
    bound = float(sim.network_omega2().max())
    # a bound, and as tight as docs/contact-law.md says: measured 1.313 x exact, so a
    # bound 3 % looser fails
    assert exact <= bound <= 1.35 * exact
    assert sim.critical_dt <= 2.0 / np.sqrt(exact)


def test_no_tangential_chatter_at_0_9_critical():
    servo = ServoPacking(36, KN / 1e4, KN, safety_factor=0.9, check_every=200)
    sim, triggers = servo.make(False)
    chatter = Chatter()
    sim.run(4000, triggers=triggers + [Trigger(1, chatter)])
    assert chatter.fraction < 0.03             # measured 1.0 %, margin 3x; 48 % at the old bound


def test_a_step_made_too_long_stops_naming_the_particle(packing, tmp_path):
    packing.save_checkpoint(tmp_path / "c.npz")
    sim = Simulation.from_checkpoint(tmp_path / "c.npz")     # leaves the fixture untouched
    assert sim.critical_dt == packing.critical_dt
    sim.set_time_step(1.6 * sim.critical_dt, validate=False)
    with pytest.raises(InstabilityError,
                       match=r"step \d+: time step .* x the critical step .* particle \d+ "
                             r"\(\d+ contacts\)"):
        sim.run(2 * Simulation.TIME_STEP_CHECK_EVERY)    # seen at two checks in a row


def test_contact_damping_shortens_the_critical_step_by_the_leapfrog_factor():
    """Central differences with damping ratio zeta are stable up to 2 (sqrt(1 + z^2) - z)."""
    servo = ServoPacking(36, KN / 1e4, KN, check_every=200)
    particles, walls = servo.scene()
    plain = Simulation(Scene(particles, ContactLaw(KN), walls, []))
    damping = ContactDamping(0.3)
    damped = Simulation(Scene(particles, ContactLaw(KN), walls, [damping]))
    zeta = damping.damping_ratio
    assert damped.critical_dt == pytest.approx(
        plain.critical_dt * (np.sqrt(1.0 + zeta ** 2) - zeta), rel=1e-12)


def test_largest_eigenvalue_kernel_agrees_with_lapack_and_uses_ieee_operations_only():
    """The network bound's eigenvalues: Jacobi rotations (bitwise the same on every CPU)
    against numpy's eigvalsh, on random PSD matrices over 12 decades, diagonal, zero and
    repeated-eigenvalue ones, with the mass scaling M^-1/2 A M^-1/2."""
    from dembench.engine import kernels as K

    rng = np.random.default_rng(7)
    n = 3000
    g = rng.normal(size=(n, 3, 3))
    a3 = g @ np.transpose(g, (0, 2, 1)) * rng.lognormal(0.0, 6.0, size=(n, 1, 1))
    a3[:10] = np.diag([1.0, 2.0, 3.0])
    a3[10:20] = 0.0
    a3[20:30] = 5.0 * np.eye(3)
    a3[30:40] = np.diag([4.0, 4.0, 1.0])
    a3[40:50] = [[1.0, 1e-200, 0.0], [1e-200, 2.0, 0.0], [0.0, 0.0, 0.5]]   # theta huge
    rows = np.stack([a3[:, 0, 0], a3[:, 0, 1], a3[:, 0, 2], a3[:, 1, 1], a3[:, 1, 2],
                     a3[:, 2, 2]], axis=1)
    inv_mass, inv_inertia = rng.lognormal(0.0, 2.0, n), rng.lognormal(0.0, 2.0, n)
    out = np.empty(n)
    K.largest_scaled_eigenvalues(rows, inv_mass, inv_inertia, out)
    d = np.sqrt(np.stack([inv_mass, inv_mass, inv_inertia], axis=1))
    expected = np.linalg.eigvalsh(a3 * d[:, :, None] * d[:, None, :])[:, -1]
    scale = np.maximum(np.abs(expected), 1e-300)
    np.testing.assert_array_less(np.abs(out - expected) / scale, 1e-13)
    assert np.all(out[10:20] == 0.0)
    # diag(1, 2, 3) scaled by (1/m, 1/m, 1/I): the largest of 2/m and 3/I (no rotation made;
    # sqrt(x)^2 is x to a rounding)
    np.testing.assert_allclose(out[:10], np.maximum(2.0 * inv_mass[:10], 3.0 * inv_inertia[:10]),
                               rtol=1e-15)
