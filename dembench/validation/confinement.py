"""Stability cases under load: a packing at 10 MPa, pentagons wedged in a platen's corner."""

from __future__ import annotations

import numpy as np

from ..engine import (ContactDamping, ContactFriction, ContactLaw, Gravity, LineWall, Particles,
                      Scene, SegmentWall, Simulation, WallServo)
from ..packing import lattice_box
from .harness import upper
from .runs import Case, run_case, window
from .scenes import OVERLAP_NOTE, ServoPacking, box_domain, wall_work_scale
from .standard import DENSITY, KN, SIZE


def confinement_10mpa(quick=False):
    """A dense packing brought to 10 MPa by servo walls at k_n / sigma0 = 1e4."""
    n = 49 if quick else 400
    pressure = 1e7
    kn = 1e4 * pressure       # k_n / sigma0 = 1e4, the documented working range
    packing = ServoPacking(n, pressure, kn, check_every=200)
    name = f"dense packing of {n} under 10 MPa (servo walls, k_n = {kn:g} Pa)"
    steps = 16000 if quick else 60000
    _, walls = packing.scene()
    return run_case(Case(name, packing.make, steps, box_domain(walls, SIZE), wall_work_scale,
                         1e-2, packing.overlap_bound, overlap_note=OVERLAP_NOTE,
                         energy_note="scale: work done by the walls", every=20,
                         det_steps=window(quick), on_resume=packing.follow,
                         det_align=packing.check_every,
                         observers=[packing.stress_observer()],
                         extra=packing.equilibrium_rows(
                             name, 0.02, 1e-2, "2 x the 4.7e-3 max of docs/contact-law.md at "
                                               "k_n/sigma0 = 1e4")))


def corner_wedge(quick=False):
    """Pentagons pressed by a servo platen into the corners between the platen and the walls.

    The platen (a SegmentWall, a box with corners) leaves a gap of 0.4 sizes to
    each side wall: particles wedge between the platen's corner and the wall.
    """
    name = "wedged between a side wall and a platen corner"
    gap = 0.4 * SIZE
    sigma = KN / 1e3
    particles, _ = lattice_box(18, SIZE, spacing=1.05, width=5, size_spread=0.2, seed=21)
    pos = particles.positions
    rmax = float(particles.shapes.circumradius.max())
    width = float(np.ptp(pos[:, 0])) + 2.0 * rmax + 0.1 * SIZE
    x_shift = 0.5 * width - 0.5 * (pos[:, 0].min() + pos[:, 0].max())
    y_shift = 0.7 * SIZE - pos[:, 1].min()
    y_platen = pos[:, 1].max() + y_shift + 0.7 * SIZE
    domain = (-SIZE, -SIZE, width + SIZE, y_platen + 2 * SIZE)
    force = sigma * (width - 2.0 * gap)

    def make(parallel):
        particles, _ = lattice_box(18, SIZE, spacing=1.05, width=5, size_spread=0.2, seed=21)
        p = Particles(particles.shapes, particles.shape_index,
                      particles.positions + [x_shift, y_shift], particles.angles,
                      density=DENSITY)
        walls = [LineWall((0.0, 0.0), (0.0, 1.0), name="floor"),
                 LineWall((0.0, 0.0), (1.0, 0.0), name="left"),
                 LineWall((width, 0.0), (-1.0, 0.0), name="right"),
                 SegmentWall((width - gap, y_platen), (gap, y_platen), thickness=SIZE,
                             name="platen")]
        effects = [Gravity(), ContactFriction(0.3), ContactDamping(0.3)]
        probe = Simulation(Scene(p, ContactLaw(KN), walls, effects))     # the run's dt
        speed = 2e-4 * SIZE / probe.dt
        return Simulation(Scene(p, ContactLaw(KN), walls,
                                effects + [WallServo("platen", force, speed / force, speed)]),
                          parallel=parallel, domain=domain), []

    steps = 15000 if quick else 60000
    bound = 3.0 * 2.9e-2     # k_n/sigma = 1e3: 3 x the documented max S/A

    def extra(sim, mon):
        f = sim.wall_force("platen")[1]        # the particles push the platen up
        moved = -sim.walls.displacement[3, 1] / SIZE
        return [upper(name, "|platen force / target - 1|", abs(f / force - 1.0), 0.05,
                      f"platen moved {moved:.2f} sizes, z = {sim.coordination_number():.2f}")]

    return run_case(Case(name, make, steps, domain, wall_work_scale, 1e-2, bound,
                         overlap_note="3 x the documented max S/A at k_n/sigma = 1e3",
                         energy_note="scale: work done by the platen", every=20,
                         det_steps=window(quick), extra=extra))
