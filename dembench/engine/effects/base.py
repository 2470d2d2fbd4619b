"""What an effect is: a validated description, and the operation it becomes in a run.

An ``Effect`` (a frozen dataclass) only describes; ``Simulation`` calls its
``attach(sim)``, which returns an ``Operation`` holding the effect's arrays and
behaviour. The operation fills the kernel arguments it owns (``KernelArgs``:
an argument left ``None`` compiles its branch away, so an effect not named
costs nothing) and may act at fixed points of the step, in this order::

    start(sim)        once, after the first evaluation (and after a restore)
    -- each step --
    kick, drift, walls move, neighbour lists, contact forces
    loads(sim)        boundary loads on the particles (before they are summed)
    sum per particle, kick
    account(sim)      bookkeeping of the step just taken (wall shares of losses)
    control(sim)      choose what the next step does (wall velocities)

``energy(sim)`` returns the energy terms it owns; ``state()`` / ``meta()`` name
what a checkpoint keeps, ``restore(arrays, meta)`` puts it back; ``config()``
is the effect as it acts now (a servo's target may have changed).

A new effect is one module in this package: the classes defined here are found
by name (``effect_types``) and exported by ``dembench.engine``.
"""

from __future__ import annotations

import dataclasses

import numpy as np


class Effect:
    """Base of the effects a scene can name."""

    def attach(self, sim) -> "Operation":
        raise NotImplementedError

    def to_dict(self) -> dict:
        d = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            d[f.name] = (list(v) if isinstance(v, tuple)
                         else v.to_dict() if hasattr(v, "to_dict") else v)
        return {"type": type(self).__name__, **d}


def effect_types() -> dict:
    """Effect classes by name (every subclass of Effect, once its module is imported)."""
    out, todo = {}, [Effect]
    while todo:
        for c in todo.pop().__subclasses__():
            out[c.__name__] = c
            todo.append(c)
    return out


def effect_from_dict(d: dict) -> Effect:
    d = dict(d)
    cls = effect_types()[d.pop("type")]
    return cls.from_dict(d) if hasattr(cls, "from_dict") else cls(**d)


class KernelArgs:
    """The step kernels' effect arguments; each is ``None`` or owned by one operation.

    friction : [mu, k_t] of particle pairs;  wall_friction : (W, 2) per wall
    damping : [zeta];  gravity : (2,) m/s^2;  local_damping : [alpha]
    friction_force (N, 3), friction_work (N,) : tangential force and its work
    external_force (N, 3), external_work (N,) : boundary loads and their work
    """

    NAMES = ("friction", "wall_friction", "damping", "gravity", "local_damping",
             "friction_force", "friction_work", "external_force", "external_work")

    def __init__(self):
        for k in self.NAMES:
            setattr(self, k, None)
        self._owner = {}

    def claim(self, owner, **values):
        for k, v in values.items():
            if k not in self.NAMES:
                raise AttributeError(f"KernelArgs has no argument {k!r}")
            if k in self._owner:
                new, old = type(owner.effect).__name__, type(self._owner[k].effect).__name__
                raise ValueError(f"effects: {new} named more than once (kernel argument {k!r})"
                                 if new == old else
                                 f"effects: {new} cannot be combined with {old} (both set the "
                                 f"kernel argument {k!r})")
            self._owner[k] = owner
            setattr(self, k, v)


class Operation:
    """An effect at work in one simulation; the hooks do nothing unless overridden."""

    def __init__(self, effect, sim):
        self.effect = effect

    def start(self, sim):
        pass

    def loads(self, sim):
        pass

    def account(self, sim):
        pass

    def control(self, sim):
        pass

    def energy(self, sim) -> dict:
        return {}

    def state(self) -> dict:
        return {}

    def meta(self) -> dict:
        return {}

    def restore(self, arrays, meta):
        for k, v in self.state().items():
            v[...] = arrays[k]

    def config(self) -> Effect:
        return self.effect


def as_array(*values) -> np.ndarray:
    return np.array(values, dtype=np.float64)
