"""Stability cases at the degenerate contacts: vertex on vertex, and nearly parallel edges."""

from __future__ import annotations

import numpy as np

from ..engine import (ContactDamping, ContactFriction, ContactLaw, Gravity, LineWall, Particles,
                      Scene, Simulation, Trigger)
from ..geometry import ShapeTable, pentagon
from .harness import information, upper
from .runs import Case, run_case, window
from .scenes import coefficient, energy_overlap_bound, slab_polygon, two_pentagons
from .standard import DENSITY, G, KN, SIZE, circumradius, inradius


def vertex_vertex_impact(quick=False):
    """Two pentagons vertex to vertex, approaching at 2 x 0.5 m/s (head-on, offset, spin)."""
    rows = []
    variants = [("head-on", 0.0, 0.0, []), ("offset 5% + spin, mu=0.5", 0.05, 20.0,
                                            [ContactFriction(0.5)])]
    if not quick:
        variants.insert(1, ("offset 1e-6 size", 1e-6, 0.0, []))
        variants.append(("offset 20% + spin, mu=0.5, e=0.5", 0.2, -40.0,
                         [ContactFriction(0.5), ContactDamping(0.5)]))
    v = 0.5
    for label, offset, spin, effects in variants:
        name = f"vertex-vertex impact, {label}"

        def make(parallel, offset=offset, spin=spin, effects=effects):
            p = two_pentagons(offset, v, spin)
            return Simulation(Scene(p, ContactLaw(KN), [], list(effects)), parallel=parallel,
                              domain=(-1.0, -1.0, 1.0, 1.0)), []

        sim0, _ = make(False)
        k0 = sim0.energy()["kinetic"]
        s_bound = energy_overlap_bound(k0 * 1.001, coefficient(SIZE), sim0.bodies.area[0])

        def extra(sim, mon, k0=k0, effects=effects, name=name):
            out = []
            e = sim.energy()
            separated = sim.contacts()["contact_i"].size == 0
            out.append(upper(name, "still in contact at the end (1 = yes)", 0 if separated else 1,
                             0))
            if not effects:
                err = abs(e["kinetic"] - k0) / k0
                out.append(upper(name, "|kinetic after - before| / before (e=1, mu=0)", err,
                                 1e-6))
            return out

        rows += run_case(Case(name, make, 1000, (-1.0, -1.0, 1.0, 1.0),
                              lambda s, k0=k0: k0, 1e-3, s_bound,
                              overlap_note="c S^2/2 <= initial kinetic energy",
                              energy_note="scale: initial kinetic energy",
                              det_steps=window(quick), det_start=0, extra=extra))
    return rows


def vertex_on_vertex_rest(quick=False):
    """A pentagon balanced vertex-down on the top vertex of another standing on the floor."""
    name = "vertex resting on a vertex"
    poly = pentagon(SIZE)
    rc = circumradius(poly)
    r_in = inradius(poly)
    shapes = ShapeTable.from_polygons([poly])
    y0 = r_in + 1e-4 * SIZE
    y1 = y0 + 2.0 * rc + 1e-4 * SIZE
    domain = (-0.1, -0.01, 0.1, 0.1)

    def make(parallel):
        p = Particles(shapes, [0, 0], [[0.0, y0], [0.0, y1]], [0.0, np.pi], density=DENSITY)
        floor = LineWall((0.0, 0.0), (0.0, 1.0), name="floor")
        return Simulation(Scene(p, ContactLaw(KN), [floor],
                                [Gravity(), ContactFriction(0.5), ContactDamping(0.3)]),
                          parallel=parallel, domain=domain), []

    sim0, _ = make(False)
    mass = float(sim0.bodies.mass[0])
    area = sim0.bodies.area[0]
    # everything the particles can release falling to the floor, plus nothing kinetic
    available = mass * G * (y0 - r_in) + mass * G * (y1 - r_in)
    s_bound = energy_overlap_bound(available, coefficient(SIZE), area)
    # static vertex on vertex: rhombus of diagonals d and d tan(54 deg), chord d tan(54 deg)
    t = np.tan(np.radians(54.0))
    d = (2.0 * mass * G / (coefficient(SIZE) * t * t)) ** (1.0 / 3.0)
    s_static = 0.5 * t * d * d / area
    seconds = 0.1 if quick else 1.0
    steps = int(seconds / sim0.dt)

    def extra(sim, mon):
        x = sim.state.positions[1, 0]
        return [information(name, "upper pentagon toppled (information)",
                            float(abs(x) > 0.1 * SIZE),
                            f"x = {x / SIZE:.3g} sizes after {seconds:g} s; static "
                            f"vertex-vertex overlap {s_static:.2g} of the area")]

    return run_case(Case(name, make, steps, domain, lambda s: mass * G * SIZE, 1e-3, s_bound,
                         overlap_note="all potential energy into one contact",
                         energy_note="scale: m g size", every=10,
                         det_steps=window(quick), extra=extra))


def parallel_edges(quick=False):
    """A pentagon sliding face down on a long flat face, the two edges tilted by 0.01-1 deg."""
    rows = []
    tilts = (0.01, 1.0) if quick else (0.01, 0.1, 1.0)
    v = 0.2
    slab = slab_polygon(SIZE)
    poly = pentagon(SIZE)
    shapes = ShapeTable.from_polygons([slab, poly])
    slab_local = shapes.polygon(0)
    pent_local = shapes.polygon(1)
    ya = -slab_local[:, 1].min()
    top = ya + slab_local[:, 1].max()
    domain = (-0.2, -0.01, 0.2, 0.2)
    # the slider starts 2 sizes from the left end of the 5.8-size face and must not
    # reach the right end (falling off the slab is a different case, see docs)
    seconds = 0.05 if quick else 0.2
    variants = [(t, []) for t in tilts]
    if not quick:
        variants.append((0.1, [ContactFriction(0.3), ContactDamping(0.5)]))
    for tilt, effects in variants:
        a = np.radians(tilt)
        rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        yb = top - (pent_local @ rot.T)[:, 1].min() + 1e-6 * SIZE
        label = f"{tilt:g} deg" + (", mu=0.3, e=0.5" if effects else ", mu=0")
        name = f"nearly parallel edges sliding, {label}"

        def make(parallel, a=a, yb=yb, effects=effects):
            p = Particles(shapes, [0, 1], [[0.0, ya], [-2.0 * SIZE, yb]], [0.0, a],
                          [[0.0, 0.0], [v, 0.0]], density=DENSITY)
            floor = LineWall((0.0, 0.0), (0.0, 1.0), name="floor")
            return Simulation(Scene(p, ContactLaw(KN), [floor], [Gravity()] + list(effects)),
                              parallel=parallel, domain=domain), []

        sim0, _ = make(False)
        mass = sim0.bodies.mass
        m1 = float(mass[1])
        k0 = 0.5 * m1 * v * v
        available = k0 + m1 * G * (yb - inradius(poly)) + float(mass[0]) * G * 1e-6
        s_bound = energy_overlap_bound(available, coefficient(SIZE, sim0.bodies.size[0]),
                                       sim0.bodies.area[1])
        steps = int(seconds / sim0.dt)
        tilt_seen = {"min": np.inf, "max": -np.inf}

        def watch(s, tilt_seen=tilt_seen):
            if s.contacts()["contact_i"].size:
                rel = np.degrees(s.state.angles[1] - s.state.angles[0])
                tilt_seen["min"] = min(tilt_seen["min"], abs(rel))
                tilt_seen["max"] = max(tilt_seen["max"], abs(rel))

        def extra(sim, mon, name=name, tilt_seen=tilt_seen):
            slid = (sim.state.positions[1, 0] + 2 * SIZE) / SIZE
            return [information(name, "relative tilt in contact, deg (information)",
                                tilt_seen["max"], f"min |tilt| {tilt_seen['min']:.3g} deg, "
                                                  f"slid {slid:.2f} sizes")]

        rows += run_case(Case(name, make, steps, domain, lambda s, k0=k0: k0, 1e-3,
                              s_bound, overlap_note="c S^2/2 <= available energy",
                              energy_note="scale: initial kinetic energy of the slider",
                              det_steps=window(quick), det_start=steps // 2, extra=extra,
                              observers=[Trigger(5, watch)]))
    return rows
