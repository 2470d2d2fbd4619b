"""The standard particle and material of the validation cases, and small helpers on polygons.

Unless a case says otherwise: a regular pentagon of equivalent diameter ``SIZE``,
density ``DENSITY``, normal stiffness ``KN``, gravity ``G``, the engine's default
time step (0.2 x critical).
"""

from __future__ import annotations

import numpy as np

from ..engine import Particles
from ..geometry import ShapeTable, pentagon

SIZE = 0.01          # equivalent diameter of the test pentagon, m
DENSITY = 2650.0     # kg/m^3
KN = 1e7             # normal stiffness, Pa
G = 9.81             # m/s^2


def one_particle(shape=None, pos=(0.0, 0.0), angle=0.0, vel=(0.0, 0.0), spin=0.0) -> Particles:
    """A single particle of ``shape`` ((n, 2) vertices, m; default the standard pentagon)."""
    shapes = ShapeTable.from_polygons([pentagon(SIZE) if shape is None else shape])
    return Particles(shapes, [0], [pos], [angle], [vel], [spin], density=DENSITY)


def inradius(poly) -> float:
    """Distance (m) from the origin (the centroid) to the nearest edge line of ``poly`` (n, 2)."""
    e = np.roll(poly, -1, axis=0) - poly
    n = np.column_stack([e[:, 1], -e[:, 0]]) / np.hypot(e[:, 0], e[:, 1])[:, None]
    return float(np.min(np.sum(n * poly, axis=1)))


def circumradius(poly) -> float:
    """Distance (m) from the origin (the centroid) to the farthest vertex of ``poly`` (n, 2)."""
    return float(np.max(np.hypot(*poly.T)))
