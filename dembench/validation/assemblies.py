"""Verification cases on assemblies: a settling pile and the energy of an undamped packing."""

from __future__ import annotations

import numpy as np

from ..engine import (ContactDamping, ContactFriction, ContactLaw, Gravity, LineWall,
                      LocalDamping, Scene, Simulation)
from ..packing import compressed_box, lattice_box
from .harness import Comparison
from .standard import G, KN, SIZE


def settling_pile(quick=False):
    """A polydisperse pile comes to rest; the floor then carries its whole weight."""
    n = 120 if quick else 600
    particles, walls = lattice_box(n, SIZE, spacing=1.15, width=12 if quick else 20,
                                   size_spread=0.2, seed=3)
    top = walls[2]
    walls = [LineWall(w.point, w.normal, friction=0.0 if w.name in ("left", "right") else None,
                      name=w.name) for w in walls if w is not top]
    sim = Simulation(Scene(particles, ContactLaw(KN), walls,
                           [Gravity(), ContactFriction(0.5), ContactDamping(0.3),
                            LocalDamping(0.7)]))
    eg0 = sim.energy()["gravitational"]
    weight = float(np.sum(sim.bodies.mass)) * G
    released = np.inf
    ke = np.inf
    for _ in range(60 if quick else 120):
        sim.run(1000)
        e = sim.energy()
        released = eg0 - e["gravitational"]
        ke = e["kinetic"]
        if ke < 1e-9 * released:
            break
    floor = -float(sim.wall_force("bottom")[1])
    return [Comparison(f"pile of {n}: final kinetic / potential energy released", ke / released,
                       0.0, ke / released, 1e-8),
            Comparison(f"pile of {n}: floor reaction / total weight", floor / weight, 1.0,
                       abs(floor / weight - 1.0), 0.005)]


def energy_drift(quick=False):
    """A frictionless packing compressed by servo walls to 10 kPa, then run undamped.

    Random velocities (rms 0.05 m/s, zero momentum) give it kinetic energy; the
    walls are then fixed and nothing feeds or removes energy.
    """
    n = 200 if quick else 1200
    steps = 4000 if quick else 20000
    particles, walls, _ = compressed_box(
        n, SIZE, pressure=1e4, normal_stiffness=KN, friction=0.0, size_spread=0.2, seed=5,
        tolerance=0.05, max_steps=60_000, wall_speed=2.5e-4 * np.sqrt(n / 1000.0),
        kinetic_tolerance=1e-3, precompress=0.02, precompress_z=2.5, precompress_steps=300)
    rng = np.random.default_rng(5)
    vel = rng.normal(0.0, 0.05 / np.sqrt(2.0), (n, 2))
    vel -= vel.mean(axis=0)
    particles.velocities = vel
    sim = Simulation(Scene(particles, ContactLaw(KN), walls, []))
    e = sim.energy()
    e0 = e["kinetic"] + e["elastic"]
    z = sim.coordination_number()
    worst = 0.0
    for _ in range(steps // 500):
        sim.run(500)
        e = sim.energy()
        worst = max(worst, abs(e["kinetic"] + e["elastic"] - e0) / e0)
    return [Comparison(f"undamped frictionless dense packing of {n} (z={z:.2f}), {steps} steps: "
                       "max |E - E0| / E0", worst, 0.0, worst, 0.005)]
