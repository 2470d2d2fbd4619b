"""Values that vary with the step, like HOOMD-blue's variants: ``value(step)``.

A variant is a pure function of the step count, so a run resumed from a
checkpoint takes exactly the values of an unbroken one.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from ..checks import check_range


@dataclass(frozen=True)
class Constant:
    """The same value at every step."""

    value: float = 1.0

    def __call__(self, step: int) -> float:
        return self.value

    def to_dict(self) -> dict:
        return {"type": "Constant", **asdict(self)}


@dataclass(frozen=True)
class Ramp:
    """From ``start`` to ``stop`` linearly over ``steps`` steps, then ``stop``.

    The value of a step is the ramp's value at its middle. With ``block`` > 1 the
    value is held over blocks of that many steps (at each block's middle).
    """

    start: float
    stop: float
    steps: int
    block: int = 1

    def __post_init__(self):
        check_range("Ramp.steps", self.steps, 0, integer=True)
        check_range("Ramp.block", self.block, 1, integer=True)

    def __call__(self, step: int) -> float:
        if self.steps == 0:
            return self.stop
        mid = step - step % self.block + 0.5 * self.block
        return self.start + (self.stop - self.start) * min(1.0, mid / self.steps)

    def to_dict(self) -> dict:
        return {"type": "Ramp", **asdict(self)}


def variant_from_dict(d):
    if d is None:
        return None
    d = dict(d)
    return {"Constant": Constant, "Ramp": Ramp}[d.pop("type")](**d)
