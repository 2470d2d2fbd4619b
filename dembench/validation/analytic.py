"""Verification cases with analytic answers: one pentagon, or two, and a wall.

2D adaptations of the Chung & Ooi (2011) DEM benchmark tests: free fall, the
restitution of a flat drop, momentum in head-on and oblique collisions, a pentagon
at rest and sliding on an incline, a vertex-first impact of a spinning pentagon.
"""

from __future__ import annotations

import numpy as np

from ..engine import (ContactDamping, ContactFriction, ContactLaw, Gravity, LineWall, Particles,
                      Scene, Simulation, Trigger)
from ..geometry import ShapeTable, pentagon
from .harness import Comparison
from .standard import DENSITY, G, KN, SIZE, circumradius, inradius, one_particle


def free_fall(quick=False):
    """Constant force: kick-drift-kick is exact, so only rounding remains."""
    p = one_particle(vel=(0.3, 2.0), spin=1.5)
    sim = Simulation(Scene(p, ContactLaw(KN), effects=[Gravity((0.0, -G))]))
    n = 2000 if quick else 20000
    sim.run(n)
    st = sim.state
    t = n * sim.dt
    y = 2.0 * t - 0.5 * G * t * t
    vy = 2.0 - G * t
    scale_y = 2.0 * t + 0.5 * G * t * t
    y1, v1, a1 = st.positions[0, 1], st.velocities[0, 1], st.angles[0]
    return [Comparison("free fall: height", y1, y, abs(y1 - y) / scale_y, 1e-10),
            Comparison("free fall: velocity", v1, vy, abs(v1 - vy) / (G * t), 1e-10),
            Comparison("free fall: angle", a1, 1.5 * t, abs(a1 - 1.5 * t) / (1.5 * t), 1e-10)]


def _flat_drop(e, safety_factor=0.2):
    """A pentagon dropped face down at 0.5 m/s onto a wall; (rebound / impact velocity, sim)."""
    r_in = inradius(pentagon(SIZE))
    v0 = 0.5
    p = one_particle(pos=(0.0, r_in + 1e-4 * SIZE), vel=(0.0, -v0))
    effects = [ContactDamping(e)] if e < 1.0 else []
    sim = Simulation(Scene(p, ContactLaw(KN), [LineWall((0.0, 0.0), (0.0, 1.0))], effects),
                     safety_factor=safety_factor)
    touched = False
    for _ in range(200000):
        sim.run(1)
        overlap = sim.neighbours.wall_contacts["overlap"]
        in_contact = overlap.size and overlap[0] > 0.0
        touched = touched or in_contact
        if touched and not in_contact:
            break
    return sim.state.velocities[0, 1] / v0, sim


def restitution(quick=False):
    rows = []
    _, sim = _flat_drop(1.0)
    ke_ratio = sim.energy()["kinetic"] / (0.5 * sim.bodies.mass[0] * 0.5 ** 2)
    rows.append(Comparison("flat drop e=1: rebound/impact kinetic energy", ke_ratio, 1.0,
                           abs(ke_ratio - 1.0), 0.005))
    # The dashpot sees half-step velocities, so the restitution converges as O(dt): at
    # the default 0.2 x critical step (~8 steps per contact) e = 0.3 comes out as 0.32;
    # at 0.05 x critical within 0.6 % for all three.
    for e in ((0.5,) if quick else (0.3, 0.5, 0.8)):
        measured, _ = _flat_drop(e, safety_factor=0.05)
        rows.append(Comparison(f"flat drop e={e} (dt = 0.05 critical): measured restitution",
                               measured, e, abs(measured - e) / e, 0.02))
    return rows


def _momenta(sim):
    """Linear (2,) and angular momentum about the origin, with the density-scaled inertia."""
    st, b = sim.state, sim.bodies
    m = b.mass * sim.density_scaling
    inertia = b.inertia * sim.density_scaling
    pos, vel = st.positions, st.velocities
    lin = np.sum(m[:, None] * vel, axis=0)
    ang = float(np.sum(m * (pos[:, 0] * vel[:, 1] - pos[:, 1] * vel[:, 0]) + inertia * st.spins))
    return lin, ang


def collisions(quick=False):
    rows = []
    shapes = ShapeTable.from_polygons([pentagon(SIZE), pentagon(0.8 * SIZE, 1.3)])
    for name, offset, angles, spins in (("head-on", 0.0, (0.0, np.pi), (0.0, 0.0)),
                                        ("oblique", 0.4 * SIZE, (0.3, 1.1), (20.0, -35.0))):
        p = Particles(shapes, [0, 1], [[-SIZE, 0.0], [SIZE, offset]], angles,
                      [[1.0, 0.0], [-1.5, 0.1]], spins, density=DENSITY)
        sim = Simulation(Scene(p, ContactLaw(KN), [],
                               [ContactFriction(0.5), ContactDamping(0.6)]))
        lin0, ang0 = _momenta(sim)
        mass, pos, vel = sim.bodies.mass, sim.state.positions, sim.state.velocities
        scale_l = float(np.sum(mass * np.hypot(*vel.T)))
        scale_a = float(np.sum(mass * np.hypot(*pos.T) * np.hypot(*vel.T)))
        sim.run(4000 if quick else 20000)
        lin, ang = _momenta(sim)
        touched = sim.energy()["viscous_loss"] > 0.0
        rows.append(Comparison(f"{name} collision: linear momentum", float(np.hypot(*lin)),
                               float(np.hypot(*lin0)), np.hypot(*(lin - lin0)) / scale_l
                               if touched else np.inf, 1e-10))
        rows.append(Comparison(f"{name} collision: angular momentum", ang, ang0,
                               abs(ang - ang0) / scale_a if touched else np.inf, 1e-10))
    return rows


def _on_incline(theta_deg, mu, seconds, settle_seconds):
    """Pentagon resting on a face on a plane inclined by theta (gravity rotated instead).

    At rest, the moment of the friction force about the centroid is balanced by
    the normal force moving downhill, which here means the face tilting until
    the chord midpoint has moved by tan(theta) * inradius. That rocking mode is
    overdamped (time constant ~0.15 s here), so the drift is measured after
    ``settle_seconds``. Returns (times (T,), x positions (T,), theta in rad).
    """
    theta = np.radians(theta_deg)
    poly = pentagon(SIZE)
    mass = DENSITY * float(ShapeTable.from_polygons([poly]).area[0])
    face = KN * (np.max(np.hypot(*(np.roll(poly, -1, 0) - poly).T)) / SIZE) ** 2
    sink = mass * G * np.cos(theta) / face
    p = one_particle(pos=(0.0, inradius(poly) - sink))
    g = (G * np.sin(theta), -G * np.cos(theta))
    sim = Simulation(Scene(p, ContactLaw(KN), [LineWall((0.0, 0.0), (0.0, 1.0), name="plane")],
                           [Gravity(g), ContactFriction(mu), ContactDamping(0.3)]))
    sim.run(int(settle_seconds / sim.dt))
    t, x = [], []
    sim.run(int(seconds / sim.dt), triggers=[Trigger(10, lambda s: (
        t.append(s.time), x.append(s.state.positions[0, 0])))])
    return np.array(t), np.array(x), theta


def incline(quick=False):
    mu = 0.5
    seconds = 0.2 if quick else 1.0
    t, x, theta = _on_incline(20.0, mu, seconds, 2.0 if quick else 4.0)
    drift = float(np.ptp(x)) / SIZE
    rows = [Comparison("incline 20 deg, mu=0.5 (tan < mu): drift / size over "
                       f"{seconds:g} s", drift, 0.0, drift, 1e-6)]
    mu = 0.3
    t, x, theta = _on_incline(30.0, mu, 0.1 if quick else 0.3, 0.05)
    acc = 2.0 * np.polyfit(t - t[0], x, 2)[0]
    expected = G * (np.sin(theta) - mu * np.cos(theta))
    rows.append(Comparison("incline 30 deg, mu=0.3 (tan > mu): acceleration, m/s^2", acc,
                           expected, abs(acc - expected) / expected, 0.01))
    return rows


def vertex_impact(quick=False):
    rc = circumradius(pentagon(SIZE))
    # A vertex points down when the shape is turned by pi (its top vertex is at +y).
    p = one_particle(pos=(0.0, rc + 1e-3 * SIZE), angle=np.pi + 0.2, vel=(0.4, -0.8), spin=30.0)
    sim = Simulation(Scene(p, ContactLaw(KN), [LineWall((0.0, 0.0), (0.0, 1.0))],
                           [ContactFriction(0.0)]))
    st = sim.state
    e0 = sim.energy()["kinetic"]
    max_force = 0.0
    touched = False
    for _ in range(20000):
        sim.run(1)
        max_force = max(max_force, float(np.abs(st.forces).max()))
        wall = sim.neighbours.wall_contacts["overlap"]
        touched = touched or wall.size and wall[0] > 0
        if touched and st.positions[0, 1] > rc + 2e-3 * SIZE:
            break
    e1 = sim.energy()["kinetic"]
    finite = np.isfinite(max_force)
    return [Comparison("vertex-first spinning impact e=1 mu=0: kinetic energy after/before",
                       e1 / e0, 1.0, abs(e1 / e0 - 1.0) if touched and finite else np.inf,
                       0.005)]
