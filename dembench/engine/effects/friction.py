"""Contact friction: a tangential spring-slider at the chord midpoint with a Coulomb limit."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...checks import check_range
from .base import Effect, Operation


@dataclass(frozen=True)
class ContactFriction(Effect):
    """Tangential spring-slider at the chord midpoint with Coulomb limit mu * F_n.

    Parameters
    ----------
    coefficient : mu between particles, >= 0
    stiffness_ratio : k_t / k_n, in (0, 1]
    wall_coefficient : mu between particles and walls whose own friction is None;
        None means the particles' mu
    """

    coefficient: float
    stiffness_ratio: float = 0.5
    wall_coefficient: float | None = None

    def __post_init__(self):
        check_range("ContactFriction.coefficient", self.coefficient, 0.0)
        check_range("ContactFriction.stiffness_ratio", self.stiffness_ratio, 0.0, 1.0,
                    low_open=True)
        if self.wall_coefficient is not None:
            check_range("ContactFriction.wall_coefficient", self.wall_coefficient, 0.0)

    def attach(self, sim):
        return _Friction(self, sim)


class _Friction(Operation):
    """Books the work of the tangential forces (in the kicks) and the moving walls' share.

    The friction loss is minus that work, plus the moving walls' share (friction
    dissipates F . (v_particle - v_wall)), minus the energy the springs hold now.
    """

    def __init__(self, e, sim):
        super().__init__(e, sim)
        kt = e.stiffness_ratio * sim.kn
        self.kt = kt
        wall_mu = e.coefficient if e.wall_coefficient is None else e.wall_coefficient
        walls = sim.walls.walls
        self.force = np.zeros((sim.n, 3))
        self.work = np.zeros(sim.n)
        self.wall_work = 0.0
        sim.args.claim(self, friction=np.array([e.coefficient, kt]),
                       wall_friction=np.array(
                           [[wall_mu if w.friction is None else w.friction, kt] for w in walls],
                           dtype=np.float64).reshape(len(walls), 2),
                       friction_force=self.force, friction_work=self.work)

    def account(self, sim):
        if sim.walls_moving:
            self.wall_work += sim.wall_share("tangential")

    def energy(self, sim):
        nl = sim.neighbours
        et = 0.5 * self.kt * (float(np.sum(nl.history ** 2))
                              + float(np.sum(nl.wall_history ** 2)))
        return dict(elastic_tangential=et,
                    friction_loss=-float(np.sum(self.work)) + self.wall_work - et)

    def state(self):
        return dict(friction_force=self.force, friction_work=self.work)

    def meta(self):
        return dict(wall_friction_work=self.wall_work)

    def restore(self, arrays, meta):
        super().restore(arrays, meta)
        self.wall_work = meta["wall_friction_work"]
