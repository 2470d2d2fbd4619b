"""A servo-controlled wall: it moves along its normal so as to carry a target force."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ...checks import check_range
from .base import Effect, Operation


@dataclass(frozen=True)
class WallServo(Effect):
    """Move wall ``wall`` along its normal so that it carries ``target_force``.

    The wall's speed into the domain is gain * (target - F), clipped to
    +-max_speed, with F the compressive normal force the wall receives (N/m).
    ``sim.effect(WallServo, wall).target_force`` may be changed during a run.
    """

    wall: int | str
    target_force: float
    gain: float
    max_speed: float

    def __post_init__(self):
        check_range("WallServo.target_force", self.target_force, 0.0)
        check_range("WallServo.gain", self.gain, 0.0, low_open=True)
        check_range("WallServo.max_speed", self.max_speed, 0.0, low_open=True)

    def attach(self, sim):
        return _WallServo(self, sim)


class _WallServo(Operation):
    def __init__(self, e, sim):
        super().__init__(e, sim)
        self.k = sim.walls.claim(e.wall, self)
        self._target = e.target_force

    @property
    def target_force(self):
        """The force the wall is to carry, N/m (may be changed during a run)."""
        return self._target

    @target_force.setter
    def target_force(self, force):
        self._target = check_range("WallServo.target_force", force, 0.0)

    def control(self, sim):
        w = sim.walls
        n = w.normal[self.k]
        compressive = -float(w.load[self.k] @ n)
        e = self.effect
        speed = np.clip(e.gain * (self._target - compressive), -e.max_speed, e.max_speed)
        w.velocity[self.k] = speed * n

    def config(self):
        return replace(self.effect, target_force=self._target)
