"""Torsional springs that tie each particle's angle to a reference angle."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...checks import check_range
from .base import Effect, Operation


@dataclass(frozen=True)
class RotationRestraint(Effect):
    """A torsional spring on every particle: torque -stiffness (angle - reference angle).

    Keeps a fabric while a loose assembly is compacted (``dembench.specimen.consolidate``
    with ``rotation="restrained"``): the particles translate into the gaps but turn
    only as far as the springs allow. The springs' work is booked as boundary work,
    so the energy balance still closes. It applies its torques as the scene's boundary
    loads and so cannot be combined with ``MembranePressure``.

    Parameters
    ----------
    stiffness : J/m per rad^2 (N m / rad per metre of thickness), > 0
    """

    stiffness: float

    def __post_init__(self):
        check_range("RotationRestraint.stiffness", self.stiffness, 0.0, low_open=True)

    def attach(self, sim):
        return Restraint(self, sim)


class Restraint(Operation):
    """The springs at work.

    Attributes
    ----------
    reference : (N,) rad, the angles the springs hold (the angles at the first step)
    force : (N, 3) load (0, 0, torque) on each particle;  work : (N,) its work, J/m
    """

    def __init__(self, e, sim):
        super().__init__(e, sim)
        self.reference = np.full(sim.n, np.nan)
        self.force = np.zeros((sim.n, 3))
        self.work = np.zeros(sim.n)
        sim.args.claim(self, external_force=self.force, external_work=self.work)

    def loads(self, sim):
        if np.isnan(self.reference).any():          # the first evaluation (a restore sets it)
            self.reference[:] = sim.state.angles
        self.force[:, 2] = -self.effect.stiffness * (sim.state.angles - self.reference)

    def energy(self, sim):
        return dict(boundary_work=float(np.sum(self.work)))

    def spring_energy(self, sim) -> float:
        """Energy the springs hold now, J/m: stiffness / 2 sum (angle - reference)^2."""
        return 0.5 * self.effect.stiffness * float(np.sum((sim.state.angles - self.reference) ** 2))

    def state(self):
        return dict(external_force=self.force, external_work=self.work,
                    _restraint_reference=self.reference)
