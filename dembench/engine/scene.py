"""What a scene is made of: particles, walls, the contact law and the effects it names.

Every constructor validates its input and raises ``ValueError`` naming the
parameter and its allowed range (``dembench.checks``), so that nothing runs on a
bad value. Walls are described in ``walls``, effects in the ``effects`` package.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..checks import check_range
from ..geometry import ShapeTable
from .effects import Effect
from .walls import LineWall, SegmentWall

__all__ = ["Particles", "ContactLaw", "Scene", "LineWall", "SegmentWall", "Effect"]


# --------------------------------------------------------------------------- particles

class Particles:
    """Convex polygon particles as a structure of arrays.

    Parameters
    ----------
    shapes : ShapeTable
    shape_index : (N,) int, row of ``shapes`` for each particle
    positions : (N, 2) centroids, m
    angles : (N,) rad, optional (0)
    velocities : (N, 2) m/s, optional (0)
    spins : (N,) rad/s, optional (0)
    density : float or (N,), kg/m^3; mass per unit thickness is density * area
    """

    def __init__(self, shapes: ShapeTable, shape_index, positions, angles=None, velocities=None,
                 spins=None, density=2650.0):
        self.shapes = shapes
        shape_index = np.asarray(shape_index, dtype=np.int64).reshape(-1)
        n = shape_index.shape[0]
        if n < 1:
            raise ValueError("shape_index: at least one particle is required")
        if shape_index.min() < 0 or shape_index.max() >= shapes.n_shapes:
            raise ValueError(f"shape_index: values must be in 0..{shapes.n_shapes - 1}")
        self.shape_index = shape_index
        self.positions = self._array("positions", positions, (n, 2))
        self.angles = self._array("angles", np.zeros(n) if angles is None else angles, (n,))
        self.velocities = self._array(
            "velocities", np.zeros((n, 2)) if velocities is None else velocities, (n, 2))
        self.spins = self._array("spins", np.zeros(n) if spins is None else spins, (n,))
        density = np.broadcast_to(np.asarray(density, dtype=np.float64), (n,)).copy()
        if not np.all(np.isfinite(density)) or np.any(density <= 0.0):
            raise ValueError(f"density: must be finite and > 0 kg/m^3 (min given {density.min()})")
        self.density = density

    @staticmethod
    def _array(name, value, shape):
        a = np.array(value, dtype=np.float64)
        if a.shape != shape:
            raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name}: values must be finite")
        return a

    @property
    def n(self) -> int:
        return int(self.shape_index.shape[0])

    @property
    def area(self) -> np.ndarray:
        """(N,) m^2"""
        return self.shapes.area[self.shape_index]

    @property
    def mass(self) -> np.ndarray:
        """(N,) kg/m"""
        return self.density * self.area

    @property
    def inertia(self) -> np.ndarray:
        """(N,) kg m^2/m about the centroid"""
        return self.density * self.shapes.polar_moment[self.shape_index]


# --------------------------------------------------------------------------- contact law

@dataclass(frozen=True)
class ContactLaw:
    """Energy-conserving normal law U = c S^2 / 2 on the overlap area S.

    With c = k_n / L^2, L the mean equivalent diameter of the pair (a wall
    contact uses the particle's), the normal force is F = c S |AB|. Two flat
    faces of length l in contact at depth d give F = k_n (l / L)^2 d; a vertex
    of interior angle a pressing a face to depth d gives
    F = 2 k_n tan^2(a/2) d^3 / L^2. Both rise continuously from zero. See
    docs/contact-law.md for the overlaps at a working stress.

    Parameters
    ----------
    normal_stiffness : k_n, Pa (N/m per m of depth, per unit thickness), > 0
    """

    normal_stiffness: float

    def __post_init__(self):
        check_range("ContactLaw.normal_stiffness", self.normal_stiffness, 0.0, low_open=True)


@dataclass
class Scene:
    """A simulation's ingredients; ``Simulation(scene)`` assembles the step from them."""

    particles: Particles
    contact: ContactLaw
    walls: list = field(default_factory=list)
    effects: list = field(default_factory=list)
