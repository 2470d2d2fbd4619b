"""A wall driven at a prescribed velocity, constant or scaled by a variant of the step."""

from __future__ import annotations

from dataclasses import dataclass, replace

from ...checks import check_vector
from ..variants import variant_from_dict
from .base import Effect, Operation


@dataclass(frozen=True)
class WallVelocity(Effect):
    """Drive wall ``wall`` (index or name) at ``velocity`` (2,) m/s.

    ``scale``, a variant (e.g. ``variants.Ramp(0, 1, steps)``), multiplies the
    velocity step by step: the wall is at rest in the simulation's first force
    evaluation and moves at ``scale(step) * velocity`` from the first step on.
    The operation's ``set_scale`` replaces the variant during a run.
    """

    wall: int | str
    velocity: tuple
    scale: object = None

    def __post_init__(self):
        object.__setattr__(self, "velocity", tuple(check_vector("WallVelocity.velocity",
                                                                self.velocity)))

    @classmethod
    def from_dict(cls, d):
        return cls(d["wall"], d["velocity"], variant_from_dict(d.get("scale")))

    def attach(self, sim):
        return _WallVelocity(self, sim)


class _WallVelocity(Operation):
    def __init__(self, e, sim):
        super().__init__(e, sim)
        self.k = sim.walls.claim(e.wall, self)
        self.scale = e.scale
        if e.scale is None:
            sim.walls.velocity[self.k] = e.velocity

    def set_scale(self, scale, sim):
        """Scale the velocity by the variant ``scale`` from the next step on."""
        self.scale = scale
        self.control(sim)

    def start(self, sim):
        self.control(sim)

    def control(self, sim):
        # the velocity of the step that starts now
        if self.scale is not None:
            f = self.scale(sim.state.step)
            v = self.effect.velocity
            sim.walls.velocity[self.k] = (v[0] * f, v[1] * f)

    def config(self):
        return replace(self.effect, scale=self.scale)
