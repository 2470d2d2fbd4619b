"""Viscous contact damping set from a coefficient of restitution."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...checks import check_range
from .base import Effect, Operation


@dataclass(frozen=True)
class ContactDamping(Effect):
    """Viscous contact damping set from a coefficient of restitution e in (0, 1].

    The damping ratio is zeta = -ln e / sqrt(pi^2 + ln^2 e); the normal dashpot
    is 2 zeta sqrt(m_eff c) |AB|, i.e. 2 zeta sqrt(m_eff k) with k = c |AB|^2 the
    stiffness of the contact's current chord, which makes e exact for face-face
    contacts (a linear spring). The tangential dashpot is 2 zeta sqrt(m_eff k_t).
    """

    restitution: float

    def __post_init__(self):
        check_range("ContactDamping.restitution", self.restitution, 0.0, 1.0, low_open=True)

    @property
    def damping_ratio(self) -> float:
        le = np.log(self.restitution)
        return float(-le / np.sqrt(np.pi ** 2 + le ** 2))

    def attach(self, sim):
        return _ContactDamping(self, sim)


class _ContactDamping(Operation):
    """The kicks book the dashpots' work on the particles; this the moving walls' share."""

    def __init__(self, e, sim):
        super().__init__(e, sim)
        self.wall_work = 0.0
        sim.args.claim(self, damping=np.array([e.damping_ratio]))

    def account(self, sim):
        if sim.walls_moving:
            self.wall_work += sim.wall_share("damping")

    def energy(self, sim):
        return dict(wall_viscous_work=self.wall_work)

    def meta(self):
        return dict(wall_viscous_work=self.wall_work)

    def restore(self, arrays, meta):
        self.wall_work = meta["wall_viscous_work"]
