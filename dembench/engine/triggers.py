"""When something happens during a run: triggers, as in HOOMD-blue, and the actions they fire.

A trigger is called with the simulation after each step and answers whether it
fires: ``Periodic(every)`` on multiples of ``every`` steps, ``At(step)`` once at
that step, ``When(condition)`` whenever ``condition(sim)`` holds (e.g. an axial
strain reached). ``Trigger(when, callback)`` calls ``callback(sim)`` when its
trigger fires; ``when`` may be an int, for ``Periodic(when)``.
``Simulation.run(n, until=trigger)`` stops the run at the first step it fires.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..checks import check_range


@dataclass(frozen=True)
class Periodic:
    """Fires on steps that are multiples of ``every`` (shifted by ``phase``)."""

    every: int
    phase: int = 0

    def __post_init__(self):
        check_range("Periodic.every", self.every, 1, integer=True)
        check_range("Periodic.phase", self.phase, 0, integer=True)

    def __call__(self, sim) -> bool:
        return (sim.state.step - self.phase) % self.every == 0


@dataclass(frozen=True)
class At:
    """Fires at step ``step`` only."""

    step: int

    def __post_init__(self):
        check_range("At.step", self.step, 0, integer=True)

    def __call__(self, sim) -> bool:
        return sim.state.step == self.step


@dataclass(frozen=True)
class When:
    """Fires on every step at which ``condition(sim)`` is true."""

    condition: Callable

    def __call__(self, sim) -> bool:
        return bool(self.condition(sim))


@dataclass
class Trigger:
    """Call ``callback(sim)`` after each step at which ``when`` fires.

    ``when`` : a trigger (``Periodic``, ``At``, ``When`` or any callable of the
    simulation) or an int ``every`` for ``Periodic(every)``.
    """

    when: object
    callback: Callable

    def __post_init__(self):
        if not callable(self.when):
            self.when = Periodic(check_range("Trigger.every", self.when, 1, integer=True))

    def __call__(self, sim):
        if self.when(sim):
            self.callback(sim)
