"""Gravity: a uniform body force on the true (unscaled) mass."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...checks import check_vector
from .base import Effect, Operation


@dataclass(frozen=True)
class Gravity(Effect):
    """Uniform body force m g on the true (unscaled) mass; ``acceleration`` in m/s^2."""

    acceleration: tuple = (0.0, -9.81)

    def __post_init__(self):
        object.__setattr__(self, "acceleration", tuple(check_vector("Gravity.acceleration",
                                                                    self.acceleration)))

    def attach(self, sim):
        return _Gravity(self, sim)


class _Gravity(Operation):
    def __init__(self, effect, sim):
        super().__init__(effect, sim)
        self.g = np.array(effect.acceleration, dtype=np.float64)
        sim.args.claim(self, gravity=self.g)

    def energy(self, sim):
        return dict(gravitational=-float(np.sum(sim.bodies.mass
                                                * (sim.state.positions @ self.g))))
