"""A flexible lateral boundary at constant pressure between two platens (a membrane)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...checks import check_range
from .. import kernels as K
from .base import Effect, Operation


@dataclass(frozen=True)
class MembranePressure(Effect):
    """A flexible lateral boundary at constant pressure, between two platens.

    On each side the outermost particle vertex in every horizontal bin (bins of
    ``bin_size`` spanning the gap between the line walls ``bottom`` and ``top``)
    is found every ``update_every`` steps; the polyline through those vertices,
    closed to the platens, carries ``pressure`` (Pa) along its inward normal,
    applied every step as point loads at the vertices. The polyline follows the
    bulging specimen and, with the platens, outlines it (``outline()`` of the
    operation, ``sim.effect(MembranePressure)``).

    Parameters
    ----------
    pressure : Pa, >= 0
    bottom, top : names or indices of horizontal line walls (normals +y and -y)
    bin_size : m; default half the mean equivalent diameter
    update_every : steps between chain updates, >= 1
    """

    pressure: float
    bottom: int | str = "bottom"
    top: int | str = "top"
    bin_size: float | None = None
    update_every: int = 10

    def __post_init__(self):
        check_range("MembranePressure.pressure", self.pressure, 0.0)
        if self.bin_size is not None:
            check_range("MembranePressure.bin_size", self.bin_size, 0.0, low_open=True)
        check_range("MembranePressure.update_every", self.update_every, 1, integer=True)

    def attach(self, sim):
        return Membrane(self, sim)


class Membrane(Operation):
    """The membrane at work: its chains of outermost vertices and the loads they carry.

    Attributes
    ----------
    chain : (4, bins) int64, rows (right owners, right vertices, left owners, left
        vertices), -1 for an empty bin
    load : (2,) total x component of the load on the right and on the left side, N/m
    force : (N, 3) load (fx, fy, torque) on each particle;  work : (N,) its work, J/m
    """

    def __init__(self, e, sim):
        super().__init__(e, sim)
        w = sim.walls
        kb, kt = w.index(e.bottom), w.index(e.top)
        for k, ny in ((kb, 1.0), (kt, -1.0)):
            if w.kind[k] != K.LINE_WALL or not np.allclose(w.normal[k], (0.0, ny)):
                raise ValueError(f"MembranePressure: wall {w.names[k]!r} must be a "
                                 f"horizontal LineWall with normal (0, {ny:+g})")
        bin_size = 0.5 * float(np.mean(sim.bodies.size)) if e.bin_size is None else e.bin_size
        gap = w.point[kt, 1] - w.point[kb, 1]
        if gap <= 0.0:
            raise ValueError("MembranePressure: the top wall must lie above the bottom wall")
        self.platens = (kb, kt)
        self.bins = max(1, int(np.ceil(gap / bin_size)))
        self.chain = -np.ones((4, self.bins), dtype=np.int64)
        self.chain_step = -1
        self.force = np.zeros((sim.n, 3))
        self.work = np.zeros(sim.n)
        self.load = np.zeros(2)
        sim.args.claim(self, external_force=self.force, external_work=self.work)

    def _span(self, sim):
        kb, kt = self.platens
        return sim.walls.point[kb, 1], sim.walls.point[kt, 1]

    def loads(self, sim):
        e = self.effect
        yb, yt = self._span(sim)
        wv, b = sim.bodies.vertices, sim.bodies
        step = sim.state.step
        if self.chain_step < 0 or step - self.chain_step >= e.update_every:
            for c, side in ((0, 1), (2, -1)):
                owner, vert = sim.kernels["membrane_chain"](wv, b.shape_nv, b.shape, yb, yt,
                                                            self.bins, side)
                self.chain[c], self.chain[c + 1] = owner, vert
            self.chain_step = step
        self.force[:] = 0.0
        for c, side in ((0, 1), (2, -1)):
            self.load[c // 2] = sim.kernels["membrane_loads"](
                self.chain[c], self.chain[c + 1], wv, sim.state.positions, e.pressure, side,
                yb, yt, self.force)

    def point_loads(self, sim):
        """Loads as points (K, 2), forces on particles (K, 2) and their ids (K,)."""
        yb, yt = self._span(sim)
        wv = sim.bodies.vertices
        pts, forces, ids = [], [], []
        for c, side in ((0, 1), (2, -1)):
            px, py, pid = K.membrane_polyline(self.chain[c], self.chain[c + 1], wv, yb, yt)
            t = np.column_stack([np.diff(px), np.diff(py)])
            f = 0.5 * self.effect.pressure * side * np.column_stack([-t[:, 1], t[:, 0]])
            segment = np.arange(len(f))
            for e in (0, 1):
                # as membrane_loads: a platen end's half at the strip's other end
                q = np.where(pid[segment + e] < 0, segment + 1 - e, segment + e)
                ok = pid[q] >= 0
                pts.append(np.column_stack([px[q], py[q]])[ok])
                forces.append(f[ok])
                ids.append(pid[q][ok])
        return np.concatenate(pts), np.concatenate(forces), np.concatenate(ids)

    def outline(self, sim) -> np.ndarray:
        """(M, 2) counter-clockwise outline of the specimen: platens and chains, m."""
        yb, yt = self._span(sim)
        sides = []
        for c in (0, 2):
            owner, vert = self.chain[c], self.chain[c + 1]
            ok = owner >= 0
            sides.append(sim.bodies.vertices[owner[ok], vert[ok]])
        right, left = sides
        return np.vstack([[[left[0, 0], yb], [right[0, 0], yb]], right,
                          [[right[-1, 0], yt], [left[-1, 0], yt]], left[::-1]])

    def energy(self, sim):
        return dict(boundary_work=float(np.sum(self.work)))

    def state(self):
        return dict(external_force=self.force, external_work=self.work, _membrane_chain=self.chain)

    def meta(self):
        return dict(membrane_step=self.chain_step)

    def restore(self, arrays, meta):
        # The bins are counted from the platens' gap when the membrane starts; a run
        # resumed after the platens moved keeps the count it started with.
        self.chain = np.array(arrays["_membrane_chain"], dtype=np.int64)
        self.bins = self.chain.shape[1]
        super().restore(arrays, meta)
        self.chain_step = meta["membrane_step"]
