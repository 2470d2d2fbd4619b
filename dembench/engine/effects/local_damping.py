"""Cundall's local (non-viscous) damping."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...checks import check_range
from .base import Effect, Operation


@dataclass(frozen=True)
class LocalDamping(Effect):
    """Cundall's local damping: -alpha |F| sign(v) per component, coefficient in [0, 1)."""

    coefficient: float = 0.7

    def __post_init__(self):
        check_range("LocalDamping.coefficient", self.coefficient, 0.0, 1.0, high_open=True)

    def attach(self, sim):
        op = Operation(self, sim)
        sim.args.claim(op, local_damping=np.array([self.coefficient]))
        return op
