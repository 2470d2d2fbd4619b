"""The pentagon DEM engine: scene objects, the simulation, contact geometry.

Typical use::

    from dembench.engine import *
    scene = Scene(particles, ContactLaw(normal_stiffness=1e8), walls=[LineWall((0, 0), (0, 1))],
                  effects=[Gravity(), ContactFriction(0.5), ContactDamping(0.5)])
    sim = Simulation(scene)
    sim.run(10_000, triggers=[Trigger(100, writer)])
"""

from .overlap import overlap, overlap_area_gradient
from .scene import (ContactDamping, ContactFriction, ContactLaw, Effect, Gravity, LineWall,
                    LocalDamping, MembranePressure, Particles, Scene, SegmentWall, WallServo,
                    WallVelocity)
from .simulation import InstabilityError, Simulation, Trigger

__all__ = ["ContactDamping", "ContactFriction", "ContactLaw", "Effect", "Gravity", "LineWall",
           "LocalDamping", "MembranePressure", "Particles", "Scene", "SegmentWall", "WallServo", "WallVelocity",
           "InstabilityError", "Simulation", "Trigger", "overlap", "overlap_area_gradient"]
