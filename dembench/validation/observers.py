"""What the stability cases watch in a run: overlaps, energy, chatter, and the state compared bitwise.

Everything is read through the engine's public parts (``sim.state``, ``sim.bodies``,
``sim.walls``, ``sim.neighbours``, ``sim.energy()``, ``sim.contacts()``).
"""

from __future__ import annotations

import numpy as np

from ..engine import Trigger


def overlap_fraction(sim) -> float:
    """Largest overlap / area of the smaller particle (walls: the particle's area)."""
    c = sim.contacts()
    if not c["contact_i"].size:
        return 0.0
    area = sim.bodies.particle_area()
    ai = area[c["contact_i"]]
    j = c["contact_j"]
    aj = np.where(j >= 0, area[np.maximum(j, 0)], np.inf)
    return float(np.max(c["contact_overlap"] / np.minimum(ai, aj)))


def state_vector(sim) -> np.ndarray:
    """Everything a bitwise comparison of two runs looks at, as one float64 vector."""
    st, e = sim.state, sim.energy()
    return np.concatenate([st.positions.ravel(), st.angles, st.velocities.ravel(), st.spins,
                           sim.neighbours.history, sim.neighbours.wall_history,
                           sim.walls.point.ravel(),
                           [e["kinetic"], e["elastic"], e["friction_loss"], e["viscous_loss"],
                            e["local_damping_loss"], e["wall_work"]]])


def mechanical(sim) -> float:
    """Kinetic + elastic + gravitational energy minus the work done on the particles, J/m."""
    e = sim.energy()
    return (e["kinetic"] + e["elastic"] + e["gravitational"] - e["wall_work"]
            - e.get("boundary_work", 0.0))


def outside(sim, domain) -> int:
    """Number of particles whose centroid is outside ``domain`` (xmin, ymin, xmax, ymax)."""
    lo, hi = np.asarray(domain[:2]), np.asarray(domain[2:])
    pos = sim.state.positions
    return int(np.count_nonzero(np.any((pos < lo) | (pos > hi), axis=1)))


def nonfinite(sim) -> int:
    """Number of NaN/inf entries in positions, angles, velocities and spins."""
    st = sim.state
    return int(np.count_nonzero(~np.isfinite(np.concatenate(
        [st.positions.ravel(), st.angles, st.velocities.ravel(), st.spins]))))


class Monitor:
    """Trigger callback recording the worst overlap and the extremes of the energy balance error."""

    def __init__(self):
        self.max_overlap = 0.0
        self.max_balance = -np.inf
        self.min_balance = np.inf
        self.observations = 0

    def __call__(self, sim):
        self.max_overlap = max(self.max_overlap, overlap_fraction(sim))
        b = sim.energy()["balance_error"]
        self.max_balance = max(self.max_balance, b)
        self.min_balance = min(self.min_balance, b)
        self.observations += 1


class FollowCritical:
    """Trigger callback keeping dt at ``fraction`` x the current critical step.

    The run checks its step against the critical step of its contacts every
    ``Simulation.TIME_STEP_CHECK_EVERY`` steps and stops when a fixed dt has come
    to exceed it (a gas clustering, a packing compressed). Fired every ``every``
    steps, well inside that period, this recomputes the critical step and sets
    dt from it, so a case "at 0.9 x critical" stays there as its contacts change.
    """

    def __init__(self, fraction, every=10):
        self.fraction = fraction
        self.every = every

    def __call__(self, sim):
        sim.critical_dt = sim.critical_time_step()
        sim.set_time_step(self.fraction * sim.critical_dt)

    def trigger(self):
        return Trigger(self.every, self)


class Chatter:
    """Trigger callback (every step) counting tangential springs that reverse sign.

    A sticking or sliding contact keeps the sign of its tangential elongation
    from one step to the next unless the sliding direction reverses, which is
    rare; an unstable tangential spring flips every step. Reads the engine's
    per-pair history (``neighbours.history``, valid between neighbour-list rebuilds).
    """

    def __init__(self):
        self.previous = None
        self.reversals = 0
        self.samples = 0

    def __call__(self, sim):
        keys, xi = sim.neighbours.keys, sim.neighbours.history.copy()
        touching = sim.neighbours.contacts["overlap"] > 0.0
        if self.previous is not None and self.previous[0] is keys:
            old = self.previous[1]
            m = touching & (xi != 0.0) & (old != 0.0)
            self.reversals += int(np.count_nonzero(np.sign(xi[m]) != np.sign(old[m])))
            self.samples += int(np.count_nonzero(m))
        self.previous = (keys, xi)

    @property
    def fraction(self) -> float:
        return self.reversals / max(self.samples, 1)
