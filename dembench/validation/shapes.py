"""Stability cases of awkward shapes and sizes: slivers, very short edges, a 10:1 size ratio."""

from __future__ import annotations

import numpy as np

from ..engine import (ContactDamping, ContactFriction, ContactLaw, Gravity, LineWall, Particles,
                      Scene, Simulation)
from ..geometry import ShapeTable, pentagon
from .harness import information, upper
from .runs import Case, run_case, window
from .scenes import box_domain, box_of, coefficient, energy_overlap_bound, short_edge_pentagon
from .standard import DENSITY, G, KN, SIZE, circumradius


def _gas_and_pile(label, shapes, n, quick, seed):
    """(a) an undamped frictionless gas of ``shapes`` in a box, (b) a pile of them settling."""
    rows = []
    # (a) undamped frictionless gas: every collision must conserve energy
    speed = 0.5
    particles, walls = box_of(shapes, n, spacing=1.05, seed=seed, speed=speed)
    domain = box_domain(walls, SIZE)
    name = f"{label}: undamped gas"

    def make_gas(parallel):
        particles, walls = box_of(shapes, n, spacing=1.05, seed=seed, speed=speed)
        return Simulation(Scene(particles, ContactLaw(KN), walls, []), parallel=parallel,
                          domain=domain), []

    sim0, _ = make_gas(False)
    b = sim0.bodies
    k0 = sim0.energy()["kinetic"]
    s_bound = energy_overlap_bound(k0, KN / float(b.size.max()) ** 2, b.area.min())
    steps = 4000 if quick else 40000
    rows += run_case(Case(name, make_gas, steps, domain, lambda s: k0, 1e-3,
                          min(s_bound, 0.25), overlap_note="c S^2/2 <= total kinetic energy",
                          energy_note="scale: initial kinetic energy", every=5,
                          det_steps=window(quick), det_start=steps // 2))
    # (b) pile settling under gravity with friction and damping
    name = f"{label}: settling pile"
    particles, walls = box_of(shapes, n, spacing=1.1, seed=seed + 1)
    walls = [w for w in walls if w.name != "top"]
    domain = box_domain(walls, SIZE)
    domain = (domain[0], domain[1], domain[2], 1.0)

    def make_pile(parallel):
        particles, walls = box_of(shapes, n, spacing=1.1, seed=seed + 1)
        walls = [w for w in walls if w.name != "top"]
        return Simulation(Scene(particles, ContactLaw(KN), walls,
                                [Gravity(), ContactFriction(0.5), ContactDamping(0.3)]),
                          parallel=parallel, domain=domain), []

    sim0, _ = make_pile(False)
    b = sim0.bodies
    steps = int((0.12 if quick else 0.8) / sim0.dt)
    eg0 = sim0.energy()["gravitational"]
    floor = walls[0].point[1]
    available = float(np.sum(b.mass * G * (sim0.state.positions[:, 1] - floor)))
    s_bound = energy_overlap_bound(available, KN / float(b.size.max()) ** 2, b.area.min())

    def released(s):
        return eg0 - s.energy()["gravitational"]

    def extra(sim, mon, name=name):
        e = sim.energy()
        return [information(name, "kinetic / released potential energy at the end (information)",
                            e["kinetic"] / max(released(sim), 1e-300),
                            f"{steps} steps, z = {sim.coordination_number():.2f}")]

    rows += run_case(Case(name, make_pile, steps, domain, released, 1e-3,
                          min(s_bound, 0.05),
                          overlap_note="min(all potential energy into one contact, 5%)",
                          energy_note="scale: potential energy released", every=5,
                          det_steps=window(quick), det_start=steps // 2, extra=extra))
    return rows


def slivers(quick=False):
    """Pentagons of aspect ratio 5:1, sizes 0.8-1.2 cm."""
    shapes = ShapeTable.from_polygons([pentagon(SIZE * (1.0 + 0.2 * s), aspect_ratio=5.0)
                                       for s in (-1.0, -0.5, 0.0, 0.5, 1.0)])
    return _gas_and_pile("sliver pentagons 5:1", shapes, 20 if quick else 120, quick, seed=11)


def short_edges(quick=False):
    """Irregular convex pentagons with one edge 1e-3 of the size."""
    rng = np.random.default_rng(7)
    shapes = ShapeTable.from_polygons([short_edge_pentagon(SIZE, 1e-3, rng) for _ in range(6)])
    return _gas_and_pile("short edge 1e-3 of size", shapes, 20 if quick else 120, quick,
                         seed=13)


def size_ratio(quick=False):
    """A 2 mm pentagon pressed by a 2 cm one into the notch between two others."""
    name = "size ratio 10:1, small particle trapped"
    big, small = 2.0 * SIZE, 0.2 * SIZE
    shapes = ShapeTable.from_polygons([pentagon(big), pentagon(small)])
    pb_ = shapes.polygon(0)
    r_big = circumradius(pb_)
    half_width = float(pb_[:, 0].max())
    y_side = float(pb_[np.argmax(pb_[:, 0]), 1])     # height of the side vertex
    ya = -pb_[:, 1].min()
    gap = 0.3 * small
    xa = half_width + 0.5 * gap
    # the small one sits in the notch above the side vertices; the third big
    # one comes down vertex first onto it
    ys = ya + y_side + 0.5 * small + 1e-3 * small
    ytop = ys + 0.5 * small + r_big + 0.02 * SIZE
    domain = (-0.1, -0.01, 0.1, 0.2)

    def make(parallel):
        p = Particles(shapes, [0, 0, 1, 0], [[-xa, ya], [xa, ya], [0.0, ys], [0.0, ytop]],
                      [0.0, 0.0, 0.3, np.pi], density=DENSITY)
        walls = [LineWall((0.0, 0.0), (0.0, 1.0), name="floor"),
                 LineWall((-xa - half_width, 0.0), (1.0, 0.0), name="left"),
                 LineWall((xa + half_width, 0.0), (-1.0, 0.0), name="right")]
        return Simulation(Scene(p, ContactLaw(KN), walls,
                                [Gravity(), ContactFriction(0.5), ContactDamping(0.3)]),
                          parallel=parallel, domain=domain), []

    sim0, _ = make(False)
    m_big = float(sim0.bodies.mass[0])
    small_area = sim0.bodies.area[1]
    # the full weight of the top particle on one vertex pressing a face of the small one
    c = coefficient(big, small)
    t2 = np.tan(np.radians(54.0)) ** 2
    d = (m_big * G / (2.0 * c * t2)) ** (1.0 / 3.0)
    s_static = np.tan(np.radians(54.0)) * d * d / small_area
    # The top particle can sink at most by the small one's size (plus the initial
    # gap) before it rests on the two others: the most energy one contact can take.
    drop = small + (ytop - ys - 0.5 * small - r_big)
    s_bound = energy_overlap_bound(m_big * G * drop, c, small_area)
    seconds = 0.05 if quick else 0.5
    steps = int(seconds / sim0.dt)

    def extra(sim, mon):
        pos = sim.state.positions
        trapped = (abs(pos[2, 0]) < xa) and (pos[2, 1] < pos[3, 1])
        cc = sim.contacts()
        on_small = (cc["contact_i"] == 2) | (cc["contact_j"] == 2)
        s_end = float(cc["contact_overlap"][on_small].max()) / small_area if on_small.any() \
            else 0.0
        return [upper(name, "small particle still between the large ones (1 = no)",
                      0 if trapped else 1, 0, f"small at ({pos[2, 0] / small:.2f}, "
                      f"{pos[2, 1] / small:.2f}) small sizes; {steps} steps, dt = "
                      f"{sim.dt:.3g} s"),
                information(name, "overlap on the small one at the end / area (information)",
                            s_end, f"static estimate, full top weight on one vertex: "
                                   f"{s_static:.3g}; K = {sim.energy()['kinetic']:.2g} J/m")]

    return run_case(Case(name, make, steps, domain, lambda s: m_big * G * SIZE, 1e-3,
                         s_bound, overlap_note="c S^2/2 <= m_big g (small size + gap)",
                         energy_note="scale: m_big g size", every=5,
                         det_steps=window(quick), extra=extra))
