"""Verlet neighbour lists with a cell grid, their contact buffers and the tangential history.

Like jax-md's ``partition.NeighborList``: a list is built from a uniform cell
grid with a Verlet skin, kept until some particle (or wall) has moved by more
than half the skin, and its per-pair buffers have a capacity; a list that
outgrows them sets ``overflow`` and is answered by reallocating 1.3 x larger
(counted in ``reallocations``), so that a growing contact network does not
reallocate every rebuild.
"""

from __future__ import annotations

import numpy as np

from . import kernels as K


class ContactBuffers:
    """Fixed-capacity per-contact arrays (force, torque, point, normal, overlap, ...)."""

    FIELDS = {"force": (2,), "torque": (2,), "point": (2,), "normal": (2,), "overlap": (),
              "chord": (), "energy": (), "tangential": (2,), "damping": (2,), "bad": ()}

    def __init__(self, torque_shape=(2,)):
        self.capacity = 0
        self.fields = dict(self.FIELDS, torque=torque_shape)
        self.arrays = {}
        self.n = 0
        self.overflow = False
        self.reallocations = 0

    def resize(self, n):
        """Hold ``n`` contacts; reallocate (``overflow``) when above the capacity."""
        self.overflow = n > self.capacity or not self.arrays
        if self.overflow:
            self.capacity = max(int(1.3 * n), 64)
            self.arrays = {k: np.zeros((self.capacity,) + s,
                                       dtype=np.int8 if k == "bad" else np.float64)
                           for k, s in self.fields.items()}
            self.reallocations += 1
        self.n = n

    def __getitem__(self, key):
        return self.arrays[key][: self.n]


def _no_pairs():
    return np.zeros((0, 2), dtype=np.int64)


class NeighbourList:
    """Candidate particle pairs and (particle, wall) pairs, rebuilt on the Verlet criterion.

    Parameters
    ----------
    bodies : Bodies
    walls : Walls
    normal_stiffness : k_n, Pa (gives each pair's coefficient c = k_n / L^2)
    skin : Verlet skin, m
    parallel : use the multi-threaded neighbour scan and history carry (an attribute
        that may change between rebuilds)
    kernels : {name: callable} of the ``kernels.NEIGHBOUR_KERNELS`` the rebuild calls
        (default ``kernels.neighbour_kernels()``); a simulation passes its
        ``Simulation.kernels``, so that an entry replaced there is called here too

    Attributes
    ----------
    pairs : (P, 2) int64, i < j, sorted;  keys : (P,) i * N + j
    history : (P,) tangential elongation of each pair's spring, m (carried over rebuilds)
    wall_pairs : (Q, 2) (particle, wall) sorted by particle; wall_keys, wall_history alike
    csr_start, csr_entry : per-particle entries 2 * pair + side (``particle_pair_csr``)
    wall_start : (N + 1,) first wall contact of each particle
    pair_c : (P,) coefficient of each pair's potential, Pa/m^2
    contacts, wall_contacts : ContactBuffers of the last evaluation
    reference_positions, reference_wall_points : where the list was built
    n_rebuilds : rebuilds so far
    """

    def __init__(self, bodies, walls, normal_stiffness, skin, parallel, kernels=None):
        self.bodies = bodies
        self.walls = walls
        self.kn = float(normal_stiffness)
        self.skin = float(skin)
        self.parallel = bool(parallel)
        self.kernels = K.neighbour_kernels() if kernels is None else kernels
        n = bodies.n
        self.pairs = _no_pairs()
        self.keys = np.zeros(0, dtype=np.int64)
        self.history = np.zeros(0)
        self.wall_pairs = _no_pairs()
        self.wall_keys = np.zeros(0, dtype=np.int64)
        self.wall_history = np.zeros(0)
        self.contacts = ContactBuffers()
        self.wall_contacts = ContactBuffers(torque_shape=())
        self.displacement2 = np.zeros(n)
        self.reference_positions = np.zeros((n, 2))
        self.reference_wall_points = walls.point.copy()
        self.n_rebuilds = 0

    @property
    def overflow(self) -> bool:
        """Whether the last rebuild outgrew the buffers' capacity (and reallocated them)."""
        return self.contacts.overflow or self.wall_contacts.overflow

    def rebuild(self, positions):
        n = self.bodies.n
        radius, skin = self.bodies.radius, self.skin
        cell = 2.0 * float(radius.max()) + skin
        x0, y0 = positions.min(axis=0) - 1e-9
        ext = positions.max(axis=0) + 1e-9 - np.array([x0, y0])
        while (int(ext[0] / cell) + 1) * (int(ext[1] / cell) + 1) > 4 * n + 64:
            cell *= 2.0
        nx, ny = int(ext[0] / cell) + 1, int(ext[1] / cell) + 1
        k = self.kernels
        pairs = k["verlet_pairs"](positions, radius, skin, x0, y0, cell, nx, ny, self.parallel)
        keys = pairs[:, 0] * n + pairs[:, 1]
        xi = np.zeros(len(pairs))
        carry = k["carry_history"]
        carry(self.keys, self.history, keys, xi, self.parallel)
        self.pairs, self.keys, self.history = pairs, keys, xi
        self._index_pairs()

        w = self.walls
        nw = len(w)
        if nw:
            wp, ws = k["wall_candidates"](positions, radius, skin, w.kind, w.normal, w.offset,
                                          w.center, w.radius)
        else:
            wp, ws = _no_pairs(), np.zeros(n + 1, dtype=np.int64)
        wkeys = wp[:, 0] * max(nw, 1) + wp[:, 1]
        wxi = np.zeros(len(wp))
        carry(self.wall_keys, self.wall_history, wkeys, wxi, self.parallel)
        self.wall_pairs, self.wall_keys, self.wall_history, self.wall_start = wp, wkeys, wxi, ws
        self.wall_contacts.resize(len(wp))
        self.reference_positions = positions.copy()
        self.reference_wall_points = w.point.copy()
        self.n_rebuilds += 1

    def _index_pairs(self):
        size = self.bodies.size
        lsum = 0.5 * (size[self.pairs[:, 0]] + size[self.pairs[:, 1]])
        self.pair_c = self.kn / (lsum * lsum)
        self.csr_start, self.csr_entry = self.kernels["particle_pair_csr"](self.pairs,
                                                                           self.bodies.n)
        self.contacts.resize(len(self.pairs))

    def restore(self, pairs, keys, history, wall_pairs, wall_keys, wall_history,
                reference_positions, reference_wall_points):
        """Put back a stored list (checkpoint) and rebuild its indices."""
        self.pairs, self.keys, self.history = pairs, keys, history
        self.wall_pairs, self.wall_keys, self.wall_history = wall_pairs, wall_keys, wall_history
        self.reference_positions = reference_positions
        self.reference_wall_points = reference_wall_points
        self._index_pairs()
        self.wall_start = np.searchsorted(wall_pairs[:, 0], np.arange(self.bodies.n + 1))
        self.wall_contacts.resize(len(wall_pairs))

    def needs_rebuild(self) -> bool:
        """Verlet criterion: largest particle plus largest wall displacement > skin / 2."""
        d = np.sqrt(self.displacement2.max()) if self.bodies.n else 0.0
        if len(self.walls):
            d += np.sqrt(np.max(np.sum((self.walls.point - self.reference_wall_points) ** 2,
                                       axis=1)))
        return d > 0.5 * self.skin

    def touching(self) -> np.ndarray:
        """Indices of the pairs in contact at the last evaluation."""
        return np.flatnonzero(self.contacts["overlap"] > 0.0)

    def contact_counts(self) -> np.ndarray:
        """(N,) number of contacts (particles and walls) of each particle at the last evaluation."""
        n = self.bodies.n
        touching = self.pairs[self.contacts["overlap"] > 0.0]
        on_wall = self.wall_pairs[self.wall_contacts["overlap"] > 0.0, 0]
        return np.bincount(touching.ravel(), minlength=n) + np.bincount(on_wall, minlength=n)

    def contacts_of(self, i) -> int:
        """Number of contacts (particles and walls) of particle i at the last evaluation."""
        return int(self.contact_counts()[i])
