"""The pentagon DEM engine: a simulation composed of parts.

    state.py       State: positions, angles, velocities, spins, forces, torques, time, step
    bodies.py      Bodies: per-particle constants and world geometry
    walls.py       LineWall, SegmentWall and Walls (their arrays in a run)
    neighbours.py  NeighbourList: cell grid, Verlet skin, pair keys, tangential history
    effects/       one module per effect: what it does to the step, its energy, its state
    variants.py    values that vary with the step (Ramp)
    triggers.py    Periodic, At, When, and Trigger(when, callback)
    simulation.py  Simulation: the step and the run loop
    kernels.py, overlap.py   the numba kernels

Typical use::

    from dembench.engine import *
    scene = Scene(particles, ContactLaw(normal_stiffness=1e8), walls=[LineWall((0, 0), (0, 1))],
                  effects=[Gravity(), ContactFriction(0.5), ContactDamping(0.5)])
    sim = Simulation(scene)
    sim.run(10_000, triggers=[Trigger(100, writer)])
"""

from . import effects, variants
from .effects import *  # noqa: F401,F403  (every effect class)
from .effects import Effect, effect_types
from .overlap import overlap, overlap_area_gradient
from .scene import ContactLaw, Particles, Scene
from .simulation import InstabilityError, Simulation
from .state import State
from .triggers import At, Periodic, Trigger, When
from .variants import Constant, Ramp
from .walls import LineWall, SegmentWall

__all__ = ["ContactLaw", "Effect", "LineWall", "Particles", "Scene", "SegmentWall",
           "InstabilityError", "Simulation", "State", "Trigger", "Periodic", "At", "When",
           "Constant", "Ramp", "effects", "variants", "overlap", "overlap_area_gradient",
           *sorted(effect_types())]
