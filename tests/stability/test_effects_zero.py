"""An effect a scene does not name costs nothing and changes nothing.

A scene without an effect must give the same result as one with the effect
present at zero magnitude. Bitwise equality is asserted: every term an effect
at zero adds is an exact zero (x + 0.0, x - 0.0 * y), so rounding cannot differ.
Timings of the same comparison: benchmarks/effects.py.
"""
import numpy as np
import pytest

from dembench.engine import (ContactDamping, ContactFriction, ContactLaw, Gravity, LocalDamping,
                             MembranePressure, Scene, Simulation)
from dembench.packing import lattice_box

BASE = [ContactFriction(0.5), ContactDamping(0.5)]


def make(effects, dt=None):
    particles, walls = lattice_box(120, 0.01, spacing=1.0, size_spread=0.3, seed=4, speed=0.3)
    return Simulation(Scene(particles, ContactLaw(1e7), walls, list(effects)), dt=dt)


def state(sim):
    e, st = sim.energy(), sim.state
    return np.concatenate([st.positions.ravel(), st.angles, st.velocities.ravel(), st.spins,
                           sim.neighbours.history,
                           [e["kinetic"], e["elastic"], e["friction_loss"], e["viscous_loss"]]])


@pytest.fixture(scope="module")
def reference():
    sim = make(BASE)
    sim.run(1500)
    e = sim.energy()
    assert e["viscous_loss"] > 0.01 * e["kinetic"]     # the comparison sees many contacts
    return sim


@pytest.mark.parametrize("zero", [Gravity((0.0, 0.0)), LocalDamping(0.0), MembranePressure(0.0)],
                         ids=lambda e: type(e).__name__)
def test_effect_at_zero_is_bitwise_absent(reference, zero):
    sim = make(BASE + [zero])
    assert sim.dt == reference.dt
    sim.run(1500)
    assert np.array_equal(state(sim), state(reference))


def test_contact_damping_with_restitution_one_is_absent():
    a, b = make([ContactFriction(0.5)]), make([ContactFriction(0.5), ContactDamping(1.0)])
    a.run(1500)
    b.run(1500)
    assert np.array_equal(state(a), state(b))
    assert b.energy()["viscous_loss"] == 0.0


def test_friction_with_zero_coefficient_is_absent():
    """Its spring never loads, so it neither changes a force nor shortens the step."""
    a = make([ContactDamping(0.5)])
    b = make([ContactDamping(0.5), ContactFriction(0.0)])
    assert b.dt == a.dt
    a.run(1500)
    b.run(1500)
    assert np.array_equal(state(a), state(b))
    assert b.energy()["friction_loss"] == 0.0 and not np.any(b.neighbours.history)
