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

from dembench import stability as st
from dembench.engine import (ContactDamping, ContactLaw, InstabilityError, LineWall, Particles, Scene,
                             Simulation, Trigger)


@pytest.fixture(scope="module")
def packing():
    """A servo packing of 36 pentagons at k_n / sigma0 = 1e4, brought to rest."""
    servo = st.ServoPacking(36, st.KN / 1e4, st.KN, check_every=200)
    sim, triggers = servo.make(False)
    sim.run(3000, triggers=triggers)
    return sim


def _frictionless_copy(sim):
    """The same particles and walls (where the servo left them), no effects."""
    p = sim.scene.particles
    particles = Particles(p.shapes, p.shape_index, sim.pos, sim.ang, density=p.density)
    walls = [w.moved_to(p) for w, p in zip(sim.walls.walls, sim.walls.point)]
    return Simulation(Scene(particles, ContactLaw(sim.kn), walls, []))


def _hessian_omega2(sim, eps=1e-9):
    """Largest eigenvalue of M^-1 H, H = -dF/du by central differences, 1/s^2."""
    n = sim.n
    q0 = np.column_stack([sim.pos, sim.ang]).ravel()

    def forces(q):
        q = q.reshape(n, 3)
        sim.pos[:] = q[:, :2]
        sim.ang[:] = q[:, 2]
        sim.update_geometry()
        sim.evaluate_forces()
        return np.column_stack([sim.force, sim.torque]).ravel()

    scale = np.tile([1.0, 1.0, 1.0 / st.SIZE], n) * st.SIZE * eps
    h = np.empty((3 * n, 3 * n))
    for k in range(3 * n):
        dq = np.zeros(3 * n)
        dq[k] = scale[k]
        h[:, k] = -(forces(q0 + dq) - forces(q0 - dq)) / (2.0 * scale[k])
    forces(q0)
    h = 0.5 * (h + h.T)
    minv = np.column_stack([sim.inv_mass, sim.inv_mass, sim.inv_inertia]).ravel()
    s = np.sqrt(minv)
    return float(np.linalg.eigvalsh(s[:, None] * h * s[None, :])[-1])


def test_network_bound_covers_the_exact_highest_frequency(packing):
    sim = _frictionless_copy(packing)
    assert sim.coordination_number() > 2.5
    exact = _hessian_omega2(sim)
    bound = float(sim.network_omega2().max())
    assert exact <= bound <= 2.0 * exact        # 1.31 x measured
    assert sim.critical_dt <= 2.0 / np.sqrt(exact)


def test_no_tangential_chatter_at_0_9_critical():
    servo = st.ServoPacking(36, st.KN / 1e4, st.KN, safety_factor=0.9, check_every=200)
    sim, triggers = servo.make(False)
    chatter = st.Chatter()
    sim.run(4000, triggers=triggers + [Trigger(1, chatter)])
    assert chatter.fraction < 0.05             # 0.6 % measured; 48 % at the old bound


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
    servo = st.ServoPacking(36, st.KN / 1e4, st.KN, check_every=200)
    particles, walls = servo.scene()
    plain = Simulation(Scene(particles, ContactLaw(st.KN), walls, []))
    damping = ContactDamping(0.3)
    damped = Simulation(Scene(particles, ContactLaw(st.KN), walls, [damping]))
    zeta = damping.damping_ratio
    assert damped.critical_dt == pytest.approx(
        plain.critical_dt * (np.sqrt(1.0 + zeta ** 2) - zeta), rel=1e-12)
