"""RotationRestraint: a torsional spring per particle, against its analytic oscillation."""

import numpy as np
import pytest

from dembench.engine import (ContactLaw, LineWall, MembranePressure, Particles, RotationRestraint,
                             Scene, Simulation)
from dembench.geometry import ShapeTable, pentagon


def spinning(spins, k=1e-3, effects=(), walls=()):
    shapes = ShapeTable.from_polygons([pentagon(0.01)])
    n = len(spins)
    p = Particles(shapes, [0] * n, [[0.05 * i, 0.0] for i in range(n)], spins=spins)
    return Simulation(Scene(p, ContactLaw(1e7), list(walls), [RotationRestraint(k), *effects]))


def test_a_free_particle_oscillates_at_sqrt_k_over_i_and_the_energy_balance_closes():
    k, w0 = 1e-3, np.array([2.0, -0.5])
    sim = spinning(w0, k)
    inertia = 1.0 / sim.bodies.inv_inertia
    omega = np.sqrt(k / inertia)                                   # rad/s
    period = 2 * np.pi / omega[0]
    steps = int(round(0.3 * period / sim.dt))
    sim.run(steps)
    t = sim.time
    # symplectic Euler: the amplitude is exact to O(dt), the phase to O(dt^2) per period
    np.testing.assert_allclose(sim.state.angles, w0 / omega * np.sin(omega * t), rtol=2e-3)
    np.testing.assert_allclose(sim.state.spins, w0 * np.cos(omega * t), rtol=2e-3,
                               atol=1e-3 * abs(w0).max())
    op = sim.effect(RotationRestraint)
    kinetic0 = 0.5 * float(np.sum(inertia * w0 ** 2))
    e = sim.energy()
    assert e["kinetic"] + op.spring_energy(sim) == pytest.approx(kinetic0, rel=2e-3)
    # the springs' work is booked: minus the energy they hold
    assert e["boundary_work"] == pytest.approx(-op.spring_energy(sim), rel=2e-3)
    assert abs(e["balance_error"]) < 2e-3 * kinetic0
    np.testing.assert_array_equal(op.reference, 0.0)
    np.testing.assert_allclose(sim.state.positions, [[0.0, 0.0], [0.05, 0.0]], atol=1e-15)  # no force


def test_bad_stiffness_is_refused_by_name_and_the_membrane_is_exclusive():
    with pytest.raises(ValueError, match="RotationRestraint.stiffness"):
        RotationRestraint(0.0)
    platens = [LineWall((0.0, -0.02), (0.0, 1.0), name="bottom"),
               LineWall((0.0, 0.02), (0.0, -1.0), name="top")]
    with pytest.raises(ValueError, match="MembranePressure cannot be combined with RotationRestraint"):
        spinning([0.0], effects=[MembranePressure(1e5)], walls=platens)
