"""The public state of a simulation: what measures, checkpoints and the validation read.

The engine's kernels update these arrays in place, so a ``State`` obtained from
``Simulation.state`` always shows the current step; ``copy()`` takes a snapshot.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np


@dataclass
class State:
    """Positions and motion of N particles at one instant (float64, SI units).

    Attributes
    ----------
    positions : (N, 2) centroids, m
    angles : (N,) body-frame rotation, counter-clockwise, rad (integrated, never wrapped)
    velocities : (N, 2) centroid velocities, m/s
    spins : (N,) angular velocities, rad/s
    forces : (N, 2) total force on each particle at the last evaluation, N/m
    torques : (N,) total torque about the centroid, N m/m
    time : s
    step : steps taken since the start
    """

    positions: np.ndarray
    angles: np.ndarray
    velocities: np.ndarray
    spins: np.ndarray
    forces: np.ndarray
    torques: np.ndarray
    time: float = 0.0
    step: int = 0

    ARRAYS = ("positions", "angles", "velocities", "spins", "forces", "torques")

    @classmethod
    def of(cls, particles) -> "State":
        """The initial state of ``Particles`` (copied), with zero forces."""
        n = particles.n
        return cls(particles.positions.copy(), particles.angles.copy(),
                   particles.velocities.copy(), particles.spins.copy(), np.zeros((n, 2)),
                   np.zeros(n))

    @property
    def n(self) -> int:
        return int(self.positions.shape[0])

    def copy(self) -> "State":
        return State(**{f.name: (getattr(self, f.name).copy() if f.name in self.ARRAYS
                                 else getattr(self, f.name)) for f in fields(self)})

    def finite(self) -> bool:
        """True when positions, angles, velocities and spins are all finite."""
        return all(bool(np.all(np.isfinite(getattr(self, k)))) for k in self.ARRAYS[:4])
