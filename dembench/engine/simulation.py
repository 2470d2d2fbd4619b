"""The simulation: a step assembled from the scene's effects, a run loop, checkpoints.

Order of one step (velocity Verlet, kick-drift-kick)::

    1. v += dt/2 a(t); x += dt v; walls move; world geometry        (kick_drift;
       the step guard: no vertex may move more than a fraction of its size)
    2. rebuild the Verlet lists when max |dx| + max |dx_wall| > skin/2
    3. pair and wall contact forces at x(t + dt), with the half-step velocities
    4. per-particle gather, body forces (gravity, local damping), v += dt/2 a
    5. wall loads, wall work, servo walls choose their next velocity
    6. instability guards (overlaps, NaN; every TIME_STEP_CHECK_EVERY steps dt
       against the critical step of the current contacts); callbacks whose
       trigger fires; checkpoint

Damping forces see the half-step velocity, as is usual for DEM leapfrog schemes;
without damping the scheme is symplectic and time-reversible.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from typing import Callable

import numba
import numpy as np

from .. import __version__
from ..geometry import ShapeTable
from . import kernels as K
from .scene import (ContactDamping, ContactFriction, ContactLaw, Gravity, LineWall, LocalDamping,
                    MembranePressure, Particles, Scene, SegmentWall, WallServo, WallVelocity,
                    effect_from_dict, effect_to_dict)


class InstabilityError(RuntimeError):
    """The run became unstable; the message names the step and the particles."""


@dataclass
class Trigger:
    """Call ``callback(sim)`` every ``every`` steps (on steps that are multiples of it)."""

    every: int
    callback: Callable

    def __post_init__(self):
        if int(self.every) < 1:
            raise ValueError(f"Trigger.every = {self.every!r}: must be >= 1")


class _Buffer:
    """Fixed-capacity per-pair arrays; a list that outgrows them is answered by reallocation."""

    FIELDS = {"force": (2,), "torque": (2,), "point": (2,), "normal": (2,), "overlap": (),
              "chord": (), "energy": (), "tangential": (2,), "damping": (2,), "bad": ()}

    def __init__(self, torque_shape=(2,)):
        self.capacity = 0
        self.fields = dict(self.FIELDS, torque=torque_shape)
        self.arrays = {}
        self.n = 0

    def resize(self, n):
        if n > self.capacity or not self.arrays:
            self.capacity = max(int(1.3 * n), 64)
            self.arrays = {k: np.zeros((self.capacity,) + s,
                                       dtype=np.int8 if k == "bad" else np.float64)
                           for k, s in self.fields.items()}
        self.n = n

    def __getitem__(self, key):
        return self.arrays[key][: self.n]


class Simulation:
    """A DEM simulation of convex polygons, composed from the effects the scene names.

    Parameters
    ----------
    scene : Scene
    dt : float, optional
        Time step, s; default ``safety_factor`` times the critical step
        (``critical_time_step``). A value above the critical step is rejected,
        and a run stops with an InstabilityError when its contacts have made
        the critical step shorter than dt (checked every
        ``TIME_STEP_CHECK_EVERY`` steps; at two checks in a row).
    safety_factor : float in (0, 1]
    skin : float, optional
        Verlet skin, m; default 0.1 of the mean equivalent diameter.
    density_scaling : float >= 1
        Inertia (mass and moment of inertia) is multiplied by this factor, for
        quasi-static phases; gravity still acts on the true mass.
    guard_overlap_fraction : float in (0, 1)
        An overlap larger than this fraction of the smaller particle's area stops
        the run (and is refused in the initial state).
    guard_step_fraction : float in (0, 1]
        A particle whose vertices move by more than this fraction of its size in
        one step stops the run: contacts could be crossed between two steps.
    domain : (xmin, ymin, xmax, ymax), optional
        A particle leaving it stops the run (checked at each list rebuild).
    parallel : bool, optional
        Use the multi-threaded kernels; default when N >= 2000 and numba has
        more than one thread. Both variants give bitwise identical results.
    """

    TIME_STEP_CHECK_EVERY = 100
    """Steps between checks of the time step against the contact network."""
    CHECKPOINT_FORMAT = 2
    """Version of the checkpoint layout (2: friction work booked in the kicks)."""

    def __init__(self, scene: Scene, dt: float | None = None, safety_factor: float = 0.2,
                 skin: float | None = None, density_scaling: float = 1.0,
                 guard_overlap_fraction: float = 0.25, guard_step_fraction: float = 0.1,
                 domain=None, parallel: bool | None = None):
        self.scene = scene
        p = scene.particles
        if not isinstance(p, Particles):
            raise TypeError("scene.particles must be a Particles instance")
        if not isinstance(scene.contact, ContactLaw):
            raise TypeError("scene.contact must be a ContactLaw")
        if not 0.0 < safety_factor <= 1.0:
            raise ValueError(f"safety_factor = {safety_factor!r}: allowed range (0, 1]")
        if not density_scaling >= 1.0:
            raise ValueError(f"density_scaling = {density_scaling!r}: must be >= 1")
        if not 0.0 < guard_overlap_fraction < 1.0:
            raise ValueError(
                f"guard_overlap_fraction = {guard_overlap_fraction!r}: allowed range (0, 1)")
        self.safety_factor = float(safety_factor)
        self.density_scaling = float(density_scaling)
        self.guard_overlap_fraction = float(guard_overlap_fraction)
        if not 0.0 < guard_step_fraction <= 1.0:
            raise ValueError(
                f"guard_step_fraction = {guard_step_fraction!r}: allowed range (0, 1]")
        self.guard_step_fraction = float(guard_step_fraction)
        self.domain = None if domain is None else np.asarray(domain, dtype=np.float64)

        n = p.n
        shapes = p.shapes
        self.n = n
        if parallel is None:
            parallel = n >= 2000 and numba.get_num_threads() > 1
        self.parallel = bool(parallel)
        variant = "parallel" if self.parallel else "serial"
        for name in ("kick_drift", "world_geometry", "pair_forces", "wall_forces", "gather_kick",
                     "carry_history"):
            setattr(self, "_" + name, getattr(getattr(K, name), variant))
        self.max_vertices = int(shapes.n_vertices.max())
        self.local_vertices = np.ascontiguousarray(shapes.local_vertices[:, : self.max_vertices])
        self.shape_nv = shapes.n_vertices.astype(np.int64)
        self.shape = p.shape_index.copy()
        self.pos = p.positions.copy()
        self.ang = p.angles.copy()
        self.vel = p.velocities.copy()
        self.spin = p.spins.copy()
        self.mass = p.mass
        self.inertia = p.inertia
        self.inv_mass = 1.0 / (self.mass * self.density_scaling)
        self.inv_inertia = 1.0 / (self.inertia * self.density_scaling)
        self.radius = shapes.circumradius[self.shape].copy()
        self.size = shapes.equivalent_diameter[self.shape].copy()
        self.area = shapes.area.copy()
        self.force = np.zeros((n, 2))
        self.torque = np.zeros(n)
        self.wv = np.zeros((n, self.max_vertices, 2))
        self.wn = np.zeros((n, self.max_vertices, 2))
        self.wo = np.zeros((n, self.max_vertices))
        self.viscous_loss = np.zeros(n)
        self.local_loss = np.zeros(n)
        self.viscous_force = np.zeros((n, 3))
        self.local_force = np.zeros((n, 3))
        self.wall_work = 0.0
        self.wall_friction_work = 0.0
        self.wall_viscous_work = 0.0
        self._over_critical = False
        self.step = 0
        self.time = 0.0
        self.kn = float(scene.contact.normal_stiffness)

        self._setup_walls(scene.walls)
        self._setup_effects(scene.effects)

        mean_size = float(np.mean(self.size))
        self.skin = 0.1 * mean_size if skin is None else float(skin)
        if not self.skin > 0.0:
            raise ValueError(f"skin = {skin!r} m: must be > 0")

        self._pairs = np.zeros((0, 2), dtype=np.int64)
        self._pair_keys = np.zeros(0, dtype=np.int64)
        self._xi = np.zeros(0)
        self._wall_pairs = np.zeros((0, 2), dtype=np.int64)
        self._wall_keys = np.zeros(0, dtype=np.int64)
        self._wall_xi = np.zeros(0)
        self._pb = _Buffer()
        self._wb = _Buffer(torque_shape=())
        self._disp2 = np.zeros(n)
        self.n_rebuilds = 0
        self._world_geometry(self.pos, self.ang, self.local_vertices, self.shape_nv, self.shape,
                         self.wv, self.wn, self.wo)
        self._rebuild()
        self._evaluate(0.0, initial=True)
        self._stiffness = np.zeros((n, 6))
        self.critical_dt = self.critical_time_step()
        if dt is None:
            dt = self.safety_factor * self.critical_dt
        dt = float(dt)
        if not (np.isfinite(dt) and 0.0 < dt <= self.critical_dt):
            raise ValueError(f"dt = {dt!r} s: allowed range (0, {self.critical_dt:.6g}] (the "
                             f"critical time step of the particles and their contacts)")
        self.dt = dt
        self._initial_energy = self._mechanical_energy()

    # ------------------------------------------------------------------ set-up

    def _setup_walls(self, walls):
        nw = len(walls)
        self.walls = list(walls)
        self.wall_names = [w.name or f"wall{k}" for k, w in enumerate(walls)]
        if len(set(self.wall_names)) != nw:
            raise ValueError(f"walls: names must be unique, got {self.wall_names}")
        self.wall_kind = np.zeros(nw, dtype=np.int64)
        self.wall_normal = np.zeros((nw, 2))
        self.wall_point = np.zeros((nw, 2))
        self.wall_velocity = np.zeros((nw, 2))
        self.wall_vertices = np.zeros((nw, 4, 2))
        self.wall_nv = np.zeros(nw, dtype=np.int64)
        self.wall_plane_n = np.zeros((nw, 4, 2))
        self.wall_plane_o = np.zeros((nw, 4))
        self.wall_center = np.zeros((nw, 2))
        self.wall_radius = np.zeros(nw)
        self.wall_load = np.zeros((nw, 2))
        self._wall_part_load = np.zeros((nw, 2))
        self._wall_box0 = np.zeros((nw, 4, 2))
        for k, w in enumerate(walls):
            if isinstance(w, LineWall):
                self.wall_kind[k] = K.LINE_WALL
                self.wall_normal[k] = w.normal
                self.wall_point[k] = w.point
            elif isinstance(w, SegmentWall):
                self.wall_kind[k] = K.POLYGON_WALL
                self.wall_normal[k] = w.normal
                self.wall_point[k] = w.start
                self._wall_box0[k] = w.box() - w.start
                self.wall_nv[k] = 4
            else:
                raise TypeError(f"walls[{k}]: expected LineWall or SegmentWall, got {type(w)}")
        self.wall_displacement = np.zeros((nw, 2))
        self.wall_offset = np.zeros(nw)
        self._update_wall_geometry()

    def _update_wall_geometry(self):
        for k in range(len(self.walls)):
            self.wall_offset[k] = self.wall_normal[k] @ self.wall_point[k]
            if self.wall_kind[k] == K.POLYGON_WALL:
                v = self._wall_box0[k] + self.wall_point[k]
                self.wall_vertices[k] = v
                K.edge_planes(v, 4, self.wall_plane_n[k], self.wall_plane_o[k])
                self.wall_center[k] = v.mean(axis=0)
                self.wall_radius[k] = np.max(np.hypot(*(v - self.wall_center[k]).T))

    def wall_index(self, wall) -> int:
        if isinstance(wall, str):
            if wall not in self.wall_names:
                raise ValueError(f"wall {wall!r}: no such wall; walls are {self.wall_names}")
            return self.wall_names.index(wall)
        wall = int(wall)
        if not 0 <= wall < len(self.walls):
            raise ValueError(f"wall = {wall}: allowed range 0..{len(self.walls) - 1}")
        return wall

    def _setup_effects(self, effects):
        self.effects = list(effects)
        kinds = [type(e) for e in effects]
        for t in (Gravity, ContactFriction, ContactDamping, LocalDamping, MembranePressure):
            if kinds.count(t) > 1:
                raise ValueError(f"effects: {t.__name__} named more than once")
        self._gravity = None
        self._friction = None
        self._wall_friction = None
        self.friction_force = None
        self.friction_work = None
        self._damping = None
        self._local = None
        self._driven = {}
        self._servos = []
        self._membrane = None
        self.external_force = None
        self.external_work = None
        for e in effects:
            if isinstance(e, Gravity):
                self._gravity = np.array(e.acceleration, dtype=np.float64)
            elif isinstance(e, ContactFriction):
                kt = e.stiffness_ratio * self.kn
                self._friction = np.array([e.coefficient, kt])
                wall_mu = e.coefficient if e.wall_coefficient is None else e.wall_coefficient
                self._wall_friction = np.array(
                    [[wall_mu if w.friction is None else w.friction, kt] for w in self.walls],
                    dtype=np.float64).reshape(len(self.walls), 2)
                self.friction_force = np.zeros((self.n, 3))
                self.friction_work = np.zeros(self.n)
            elif isinstance(e, ContactDamping):
                self._damping = np.array([e.damping_ratio])
            elif isinstance(e, LocalDamping):
                self._local = np.array([e.coefficient])
            elif isinstance(e, MembranePressure):
                self._setup_membrane(e)
            elif isinstance(e, (WallVelocity, WallServo)):
                k = self.wall_index(e.wall)
                if k in self._driven:
                    raise ValueError(f"effects: wall {self.wall_names[k]!r} is driven twice")
                self._driven[k] = e
                if isinstance(e, WallVelocity):
                    self.wall_velocity[k] = e.velocity
                else:
                    self._servos.append((k, e))
            else:
                raise TypeError(f"effects: unknown effect {e!r}")

    def _setup_membrane(self, e):
        kb, kt = self.wall_index(e.bottom), self.wall_index(e.top)
        for k, ny in ((kb, 1.0), (kt, -1.0)):
            if self.wall_kind[k] != K.LINE_WALL or not np.allclose(self.wall_normal[k],
                                                                    (0.0, ny)):
                raise ValueError(f"MembranePressure: wall {self.wall_names[k]!r} must be a "
                                 f"horizontal LineWall with normal (0, {ny:+g})")
        bin_size = 0.5 * float(np.mean(self.size)) if e.bin_size is None else e.bin_size
        gap = self.wall_point[kt, 1] - self.wall_point[kb, 1]
        if gap <= 0.0:
            raise ValueError("MembranePressure: the top wall must lie above the bottom wall")
        self._membrane = e
        self._membrane_walls = (kb, kt)
        self._membrane_bins = max(1, int(np.ceil(gap / bin_size)))
        self._membrane_chain = -np.ones((4, self._membrane_bins), dtype=np.int64)
        self._membrane_step = -1
        self.external_force = np.zeros((self.n, 3))
        self.external_work = np.zeros(self.n)
        self.membrane_load = np.zeros(2)

    def _apply_membrane(self):
        e = self._membrane
        kb, kt = self._membrane_walls
        yb, yt = self.wall_point[kb, 1], self.wall_point[kt, 1]
        if self._membrane_step < 0 or self.step - self._membrane_step >= e.update_every:
            for c, side in ((0, 1), (2, -1)):
                owner, vert = K.membrane_chain(self.wv, self.shape_nv, self.shape, yb, yt,
                                               self._membrane_bins, side)
                self._membrane_chain[c], self._membrane_chain[c + 1] = owner, vert
            self._membrane_step = self.step
        self.external_force[:] = 0.0
        for c, side in ((0, 1), (2, -1)):
            self.membrane_load[c // 2] = K.membrane_loads(
                self._membrane_chain[c], self._membrane_chain[c + 1], self.wv, self.pos,
                e.pressure, side, yb, yt, self.external_force)

    def membrane_point_loads(self):
        """Membrane loads as points (K, 2), forces on particles (K, 2) and their ids (K,)."""
        if self._membrane is None:
            raise ValueError("membrane_point_loads: the scene has no MembranePressure")
        kb, kt = self._membrane_walls
        yb, yt = self.wall_point[kb, 1], self.wall_point[kt, 1]
        pts, forces, ids = [], [], []
        for c, side in ((0, 1), (2, -1)):
            px, py, pid = K.membrane_polyline(self._membrane_chain[c], self._membrane_chain[c + 1],
                                              self.wv, yb, yt)
            t = np.column_stack([np.diff(px), np.diff(py)])
            f = 0.5 * self._membrane.pressure * side * np.column_stack([-t[:, 1], t[:, 0]])
            for e in (0, 1):
                q = np.arange(len(f)) + e
                ok = pid[q] >= 0
                pts.append(np.column_stack([px[q], py[q]])[ok])
                forces.append(f[ok])
                ids.append(pid[q][ok])
        return np.concatenate(pts), np.concatenate(forces), np.concatenate(ids)

    def membrane_outline(self) -> np.ndarray:
        """(M, 2) counter-clockwise outline of the specimen: platens and membrane chains, m."""
        if self._membrane is None:
            raise ValueError("membrane_outline: the scene has no MembranePressure")
        kb, kt = self._membrane_walls
        yb, yt = self.wall_point[kb, 1], self.wall_point[kt, 1]
        sides = []
        for c in (0, 2):
            owner, vert = self._membrane_chain[c], self._membrane_chain[c + 1]
            ok = owner >= 0
            sides.append(self.wv[owner[ok], vert[ok]])
        right, left = sides
        return np.vstack([[[left[0, 0], yb], [right[0, 0], yb]], right,
                          [[right[-1, 0], yt], [left[-1, 0], yt]], left[::-1]])

    def critical_time_step(self) -> float:
        """Critical time step of the particles in their current contacts, s.

        dt_crit = 2 / max_i omega_i, with omega_i the larger of two bounds of
        the highest angular frequency that involves particle i:

        * a single contact of the stiffest kind it could make: a flat face of
          its longest edge l against an equal face or a wall, stiffness
          k_n (l / L)^2 (k_t when larger and some friction coefficient is
          above 0), along a line at the circumradius r,
          omega^2 = 2 k (1/m + r^2/I) (j as light as i);
        * the contacts it has now (``kernels.network_stiffness``): their
          normal, tangential and rocking stiffnesses at their actual lever
          arms, summed. Several contacts per particle raise the frequency; in
          dense packings this bound is the larger (dt_crit 0.7-0.8 of the
          first).

        The run checks the step against this every ``TIME_STEP_CHECK_EVERY``
        steps, since the network changes.
        """
        shapes = self.scene.particles.shapes
        edge = shapes.max_edge[self.shape]
        k = self.kn * (edge / self.size) ** 2
        k = np.maximum(k, self._loaded_kt())
        omega2 = np.maximum(2.0 * k * (self.inv_mass + self.radius ** 2 * self.inv_inertia),
                            self._network_omega2())
        self._stiffest = int(np.argmax(omega2))
        # Dashpots fed with half-step velocities lower the leapfrog's limit from
        # omega dt = 2 to 2 (sqrt(1 + zeta^2) - zeta) (central differences).
        zeta = 0.0 if self._damping is None else float(self._damping[0])
        return float(2.0 * (np.sqrt(1.0 + zeta * zeta) - zeta) / np.sqrt(omega2[self._stiffest]))

    def _loaded_kt(self) -> float:
        """k_t, or 0 when no tangential spring can carry a load (no friction, or mu = 0)."""
        if self._friction is None or not (self._friction[0] > 0.0
                                          or np.any(self._wall_friction[:, 0] > 0.0)):
            return 0.0
        return float(self._friction[1])

    def _network_omega2(self) -> np.ndarray:
        """Largest eigenvalue (N,) of M_i^-1 A_i over the current contacts, 1/s^2."""
        pb, wb, a = self._pb, self._wb, self._stiffness
        K.network_stiffness(self._pairs, self._pair_c, pb["chord"], pb["point"], pb["normal"],
                            self._wall_pairs, wb["chord"], wb["point"], wb["normal"], self.pos,
                            self.size, self.kn, self._loaded_kt(), a)
        sm = np.sqrt(self.inv_mass)
        sr = np.sqrt(self.inv_inertia)
        scaled = np.empty((self.n, 3, 3))
        scaled[:, 0, 0] = a[:, 0] * sm * sm
        scaled[:, 0, 1] = scaled[:, 1, 0] = a[:, 1] * sm * sm
        scaled[:, 0, 2] = scaled[:, 2, 0] = a[:, 2] * sm * sr
        scaled[:, 1, 1] = a[:, 3] * sm * sm
        scaled[:, 1, 2] = scaled[:, 2, 1] = a[:, 4] * sm * sr
        scaled[:, 2, 2] = a[:, 5] * sr * sr
        return np.linalg.eigvalsh(scaled)[:, -1]

    def _check_time_step(self):
        """Stop the run when the contact network has made the time step unstable.

        Only an excess seen at two checks in a row counts: a contact made and
        lost between checks (a particle of a gas briefly touching two others)
        does not last long enough for an instability to grow.
        """
        self.critical_dt = self.critical_time_step()
        previous, self._over_critical = self._over_critical, self.dt > self.critical_dt
        if previous and self._over_critical:
            i = self._stiffest
            z = (int(np.count_nonzero(self._pb["overlap"][self._csr_entry[
                self._csr_start[i]:self._csr_start[i + 1]] >> 1] > 0.0))
                 + int(np.count_nonzero(self._wb["overlap"][
                     self._wall_start[i]:self._wall_start[i + 1]] > 0.0)))
            raise InstabilityError(
                f"step {self.step}: time step {self.dt:.4g} s is {self.dt / self.critical_dt:.3g}"
                f" x the critical step {self.critical_dt:.4g} s of the current contacts, set "
                f"by particle {i} ({z} contacts); resume from a checkpoint with a smaller dt "
                f"(e.g. dt={self.safety_factor * self.critical_dt:.4g}, {self.safety_factor} x "
                f"critical)")

    # ------------------------------------------------------------------ neighbour lists

    def _rebuild(self):
        n = self.n
        if self.domain is not None:
            lo, hi = self.domain[:2], self.domain[2:]
            out = np.flatnonzero(np.any((self.pos < lo) | (self.pos > hi), axis=1))
            if out.size:
                raise InstabilityError(
                    f"step {self.step}: particles {out[:10].tolist()} left the domain "
                    f"{self.domain.tolist()}")
        cell = 2.0 * float(self.radius.max()) + self.skin
        x0, y0 = self.pos.min(axis=0) - 1e-9
        ext = self.pos.max(axis=0) + 1e-9 - np.array([x0, y0])
        while (int(ext[0] / cell) + 1) * (int(ext[1] / cell) + 1) > 4 * n + 64:
            cell *= 2.0
        nx, ny = int(ext[0] / cell) + 1, int(ext[1] / cell) + 1
        pairs = K.verlet_pairs(self.pos, self.radius, self.skin, x0, y0, cell, nx, ny,
                               self.parallel)
        keys = pairs[:, 0] * n + pairs[:, 1]
        xi = np.zeros(len(pairs))
        self._carry_history(self._pair_keys, self._xi, keys, xi)
        self._pairs, self._pair_keys, self._xi = pairs, keys, xi
        lsum = 0.5 * (self.size[pairs[:, 0]] + self.size[pairs[:, 1]])
        self._pair_c = self.kn / (lsum * lsum)
        self._csr_start, self._csr_entry = K.particle_pair_csr(pairs, n)
        self._pb.resize(len(pairs))

        nw = len(self.walls)
        if nw:
            wp, ws = K.wall_candidates(self.pos, self.radius, self.skin, self.wall_kind,
                                       self.wall_normal, self.wall_offset, self.wall_center,
                                       self.wall_radius)
        else:
            wp, ws = np.zeros((0, 2), dtype=np.int64), np.zeros(n + 1, dtype=np.int64)
        wkeys = wp[:, 0] * max(nw, 1) + wp[:, 1]
        wxi = np.zeros(len(wp))
        self._carry_history(self._wall_keys, self._wall_xi, wkeys, wxi)
        self._wall_pairs, self._wall_keys, self._wall_xi, self._wall_start = wp, wkeys, wxi, ws
        self._wb.resize(len(wp))
        self._ref_pos = self.pos.copy()
        self._wall_ref = self.wall_point.copy()
        self.n_rebuilds += 1

    def _needs_rebuild(self) -> bool:
        d = np.sqrt(self._disp2.max()) if self.n else 0.0
        if len(self.walls):
            d += np.sqrt(np.max(np.sum((self.wall_point - self._wall_ref) ** 2, axis=1)))
        return d > 0.5 * self.skin

    # ------------------------------------------------------------------ the step

    def _evaluate(self, dt, initial=False):
        pb, wb = self._pb, self._wb
        xi = self._xi.copy() if initial else self._xi
        wxi = self._wall_xi.copy() if initial else self._wall_xi
        bad_pairs = self._pair_forces(
            self._pairs, self.pos, self.vel, self.spin, self.inv_mass, self.radius, self.area,
            self.shape_nv, self.shape, self.wv, self.wn, self.wo, self._pair_c, xi, dt,
            self._friction, self._damping, self.guard_overlap_fraction,
            pb["force"], pb["torque"], pb["point"], pb["normal"], pb["overlap"], pb["chord"],
            pb["energy"], pb["tangential"], pb["damping"], pb["bad"])
        bad_walls = self._wall_forces(
            self._wall_pairs, self.pos, self.vel, self.spin, self.inv_mass, self.area, self.size,
            self.shape_nv, self.shape, self.wv, self.wn, self.wo, self.wall_kind,
            self.wall_normal, self.wall_offset, self.wall_velocity, self.wall_vertices,
            self.wall_nv, self.wall_plane_n, self.wall_plane_o, self.kn, wxi, dt,
            self._wall_friction, self._damping, self.guard_overlap_fraction,
            wb["force"], wb["torque"], wb["point"], wb["normal"], wb["overlap"], wb["chord"],
            wb["energy"], wb["tangential"], wb["damping"], wb["bad"])
        if self._membrane is not None:
            self._apply_membrane()
        bad_particles = self._gather_kick(
            dt, self._csr_start, self._csr_entry, pb["force"], pb["torque"], pb["point"],
            pb["damping"], pb["tangential"], self._wall_start, wb["force"], wb["torque"],
            wb["point"], wb["damping"], wb["tangential"], self.pos, self.mass,
            self.inv_mass, self.inv_inertia, self.vel, self.spin, self.force, self.torque,
            self.viscous_force, self.local_force, self.friction_force, self.viscous_loss,
            self.local_loss, self.friction_work, self._gravity, self._local,
            self.external_force, self.external_work)
        if len(self.walls):
            K.reduce_wall_loads(self._wall_pairs, wb["force"], len(self.walls), self.wall_load)
        if bad_pairs or bad_walls or bad_particles:
            self._raise_instability(initial)

    def _raise_instability(self, initial):
        pb, wb = self._pb, self._wb
        msgs = []
        bad = np.flatnonzero(pb["bad"])
        if bad.size:
            worst = bad[np.argmax(pb["overlap"][bad] / np.minimum(
                self.area[self.shape[self._pairs[bad, 0]]],
                self.area[self.shape[self._pairs[bad, 1]]]))]
            i, j = self._pairs[worst]
            frac = pb["overlap"][worst] / min(self.area[self.shape[i]], self.area[self.shape[j]])
            what = ("one particle lies inside the other"
                    if frac <= self.guard_overlap_fraction else
                    f"limit guard_overlap_fraction = {self.guard_overlap_fraction}")
            msgs.append(f"overlap of particles {i} and {j} is {frac:.3g} of the smaller "
                        f"particle's area ({what}); {bad.size} pair(s) flagged, "
                        f"first pairs {self._pairs[bad[:5]].tolist()}")
        badw = np.flatnonzero(wb["bad"])
        if badw.size:
            i, w = self._wall_pairs[badw[0]]
            msgs.append(f"particle {i} overlaps wall {self.wall_names[w]!r} by "
                        f"{wb['overlap'][badw[0]] / self.area[self.shape[i]]:.3g} of its area "
                        f"(limit {self.guard_overlap_fraction}); {badw.size} such contact(s)")
        nonfinite = np.flatnonzero(~(np.isfinite(self.vel).all(axis=1) & np.isfinite(self.spin)))
        if nonfinite.size:
            msgs.append(f"non-finite velocity of particles {nonfinite[:10].tolist()}")
        if initial:
            raise ValueError("initial state refused: " + "; ".join(msgs))
        raise InstabilityError(f"step {self.step}: " + "; ".join(msgs))

    def _advance(self):
        dt = self.dt
        n_fast = self._kick_drift(
            dt, self.pos, self.ang, self.vel, self.spin, self.force, self.torque, self.inv_mass,
            self.inv_inertia, self.viscous_force, self.local_force, self.friction_force,
            self.viscous_loss, self.local_loss, self.friction_work, self.external_force,
            self.external_work, self._ref_pos, self._disp2, self.local_vertices, self.shape_nv,
            self.shape, self.wv, self.wn, self.wo, self.radius, self.size,
            self.guard_step_fraction)
        if n_fast:
            self._raise_too_fast(n_fast)
        if len(self.walls):
            moving = np.any(self.wall_velocity != 0.0, axis=1)
            if moving.any():
                self.wall_point += dt * self.wall_velocity
                self.wall_displacement += dt * self.wall_velocity
                self._update_wall_geometry()
        if self._needs_rebuild():
            self._rebuild()
        self.step += 1
        self.time += dt
        self._evaluate(dt)
        if len(self.walls):
            # Power delivered by the walls to the particles over this step.
            self.wall_work -= dt * float(np.sum(self.wall_load * self.wall_velocity))
            if moving.any():
                # Friction and dashpots dissipate F . (v_particle - v_wall); the kicks
                # book F . v_particle, this the moving wall's share, by wall_work's rule.
                if self._friction is not None:
                    self.wall_friction_work += self._wall_share("tangential")
                if self._damping is not None:
                    self.wall_viscous_work += self._wall_share("damping")
            for k, servo in self._servos:
                n = self.wall_normal[k]
                compressive = -float(self.wall_load[k] @ n)
                speed = np.clip(servo.gain * (servo.target_force - compressive),
                                -servo.max_speed, servo.max_speed)
                self.wall_velocity[k] = speed * n
        if self.step % self.TIME_STEP_CHECK_EVERY == 0:
            self._check_time_step()

    def _wall_share(self, part):
        """dt * sum over wall contacts of F_part . v_wall, J/m (F on the particle)."""
        K.reduce_wall_loads(self._wall_pairs, self._wb[part], len(self.walls),
                            self._wall_part_load)
        return -self.dt * float(np.sum(self._wall_part_load * self.wall_velocity))

    def _raise_too_fast(self, n_fast):
        with np.errstate(invalid="ignore"):
            reach = self.dt * (np.hypot(self.vel[:, 0], self.vel[:, 1])
                               + np.abs(self.spin) * self.radius) / self.size
        i = int(np.argmax(np.where(np.isfinite(reach), reach, np.inf)))
        raise InstabilityError(
            f"step {self.step + 1}: particle {i} moves {reach[i]:.3g} of its size in one step "
            f"(limit guard_step_fraction = {self.guard_step_fraction}; {n_fast} such "
            f"particle(s)): contacts could be crossed between steps; reduce dt or the speeds")

    def set_servo_target(self, wall, target_force: float):
        """Change the target force (N/m) of the servo driving ``wall``."""
        k = self.wall_index(wall)
        for m, (w, servo) in enumerate(self._servos):
            if w == k:
                self._servos[m] = (w, WallServo(servo.wall, target_force, servo.gain,
                                               servo.max_speed))
                return
        raise ValueError(f"wall {self.wall_names[k]!r} has no WallServo")

    def set_time_step(self, dt: float, validate: bool = True):
        """Change the time step from now on.

        ``validate=False`` admits a step above the critical one; only meant for
        demonstrating that the instability guard stops such a run.
        """
        dt = float(dt)
        if validate and not (np.isfinite(dt) and 0.0 < dt <= self.critical_dt):
            raise ValueError(f"dt = {dt!r} s: allowed range (0, {self.critical_dt:.6g}]")
        if not (np.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt = {dt!r} s: must be finite and > 0")
        self.dt = dt

    def run(self, n_steps: int, triggers=(), checkpoint: str | os.PathLike | None = None,
            checkpoint_every: int | None = None, progress: bool | None = None):
        """Advance ``n_steps`` steps.

        Parameters
        ----------
        n_steps : int >= 0
        triggers : iterable of Trigger, called after the steps they fire on
        checkpoint, checkpoint_every : write a checkpoint file every so many steps
            (atomically: a crash leaves the previous one intact) and at the end
        progress : tqdm bar; None shows it only on a terminal and for long runs
        """
        if isinstance(n_steps, bool) or int(n_steps) != n_steps:
            raise ValueError(f"n_steps = {n_steps!r}: must be a whole number of steps")
        n_steps = int(n_steps)
        if n_steps < 0:
            raise ValueError(f"n_steps = {n_steps}: must be >= 0")
        if checkpoint_every is not None and int(checkpoint_every) < 1:
            raise ValueError(f"checkpoint_every = {checkpoint_every!r}: must be >= 1")
        triggers = list(triggers)
        bar = None
        if progress or (progress is None and n_steps >= 2000 and sys.stderr.isatty()):
            from tqdm import tqdm
            bar = tqdm(total=n_steps, unit="step", mininterval=0.5)
        try:
            for _ in range(n_steps):
                self._advance()
                for t in triggers:
                    if self.step % t.every == 0:
                        t.callback(self)
                if checkpoint is not None and checkpoint_every and \
                        self.step % int(checkpoint_every) == 0:
                    self.save_checkpoint(checkpoint)
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
        if checkpoint is not None:
            self.save_checkpoint(checkpoint)
        return self

    # ------------------------------------------------------------------ observables

    def _mechanical_energy(self) -> float:
        e = self.energy(_with_balance=False)
        return (e["kinetic"] + e["elastic"] + e["gravitational"] + e["friction_loss"]
                + e["viscous_loss"] + e["local_damping_loss"] - e["wall_work"]
                - e["boundary_work"])

    def _tangential_energy(self) -> float:
        if self._friction is None:
            return 0.0
        return 0.5 * self._friction[1] * (float(np.sum(self._xi ** 2))
                                          + float(np.sum(self._wall_xi ** 2)))

    def energy(self, _with_balance=True) -> dict:
        """Energy bookkeeping, J/m.

        Returns a dict with ``kinetic_translation``, ``kinetic_rotation``,
        ``kinetic``, ``elastic_normal``, ``elastic_tangential``, ``elastic``,
        ``gravitational`` (-sum m g . x), the accumulated ``friction_loss``
        (minus the tangential forces' work relative to the bodies they act
        between, minus the energy their springs hold now), ``viscous_loss``,
        ``local_damping_loss``, the ``wall_work`` and the
        ``boundary_work`` (membrane pressure) done on the particles, and
        ``balance_error``: (kinetic + elastic + gravitational + losses - work
        done) minus its initial value.
        """
        m_in = 1.0 / self.inv_mass
        i_in = 1.0 / self.inv_inertia
        kt_ = 0.5 * float(np.sum(m_in * np.sum(self.vel ** 2, axis=1)))
        kr_ = 0.5 * float(np.sum(i_in * self.spin ** 2))
        en = float(np.sum(self._pb["energy"])) + float(np.sum(self._wb["energy"]))
        et = self._tangential_energy()
        friction_loss = 0.0
        if self._friction is not None:
            # Work of the tangential forces is booked exactly in the kicks; what
            # the springs do not hold now was dissipated (by sliding, or when a
            # contact opened with its spring loaded).
            friction_loss = -float(np.sum(self.friction_work)) + self.wall_friction_work - et
        eg = 0.0
        if self._gravity is not None:
            eg = -float(np.sum(self.mass * (self.pos @ self._gravity)))
        out = dict(kinetic_translation=kt_, kinetic_rotation=kr_, kinetic=kt_ + kr_,
                   elastic_normal=en, elastic_tangential=et, elastic=en + et,
                   gravitational=eg, friction_loss=friction_loss,
                   viscous_loss=float(np.sum(self.viscous_loss)) + self.wall_viscous_work,
                   local_damping_loss=float(np.sum(self.local_loss)), wall_work=self.wall_work,
                   boundary_work=0.0 if self.external_work is None
                   else float(np.sum(self.external_work)))
        if _with_balance:
            out["balance_error"] = self._mechanical_energy() - self._initial_energy
        return out

    def contacts(self) -> dict:
        """Touching contacts as arrays (see docs/data-model.md), pairs first, then walls."""
        pb, wb = self._pb, self._wb
        on = np.flatnonzero(pb["overlap"] > 0.0)
        won = np.flatnonzero(wb["overlap"] > 0.0)
        wp = self._wall_pairs[won]
        return dict(
            contact_i=np.concatenate([self._pairs[on, 0], wp[:, 0]]),
            contact_j=np.concatenate([self._pairs[on, 1], -1 - wp[:, 1]]),
            contact_point=np.concatenate([pb["point"][on], wb["point"][won]]),
            contact_normal=np.concatenate([pb["normal"][on], -wb["normal"][won]]),
            contact_force=np.concatenate([pb["force"][on], -wb["force"][won]]),
            contact_overlap=np.concatenate([pb["overlap"][on], wb["overlap"][won]]),
        )

    def coordination_number(self) -> float:
        """Mean number of particle-particle contacts per particle."""
        return 2.0 * float(np.count_nonzero(self._pb["overlap"] > 0.0)) / self.n

    def wall_force(self, wall) -> np.ndarray:
        """Force (2,) that the particles exert on ``wall`` (index or name), N/m."""
        return self.wall_load[self.wall_index(wall)].copy()

    # ------------------------------------------------------------------ checkpoints

    _STATE = ("pos", "ang", "vel", "spin", "force", "torque", "viscous_force", "local_force",
              "viscous_loss", "local_loss", "_pairs", "_pair_keys", "_xi",
              "_wall_pairs", "_wall_keys", "_wall_xi", "_ref_pos", "_wall_ref", "wall_point",
              "wall_velocity", "wall_displacement", "_wall_box0")
    _FRICTION_STATE = ("friction_force", "friction_work")
    _MEMBRANE_STATE = ("external_force", "external_work", "_membrane_chain")

    def _effect_state(self):
        """Names of the state arrays that exist only with friction or a membrane."""
        return ((self._FRICTION_STATE if self._friction is not None else ())
                + (self._MEMBRANE_STATE if self._membrane is not None else ()))

    def save_checkpoint(self, path):
        """Write the full state to ``path`` (.npz) atomically (temporary file, then rename)."""
        path = os.fspath(path)
        shapes = self.scene.particles.shapes
        walls = [self._wall_spec(w) for w in self.walls]
        meta = dict(format=self.CHECKPOINT_FORMAT, version=__version__, step=self.step,
                    time=self.time, dt=self.dt,
                    wall_work=self.wall_work, wall_friction_work=self.wall_friction_work,
                    wall_viscous_work=self.wall_viscous_work, over_critical=self._over_critical,
                    initial_energy=self._initial_energy,
                    n_rebuilds=self.n_rebuilds, kn=self.kn, walls=walls,
                    effects=[effect_to_dict(self._current_effect(e)) for e in self.effects],
                    settings=dict(safety_factor=self.safety_factor, skin=self.skin,
                                  density_scaling=self.density_scaling,
                                  guard_overlap_fraction=self.guard_overlap_fraction,
                                  guard_step_fraction=self.guard_step_fraction,
                                  domain=None if self.domain is None else self.domain.tolist()))
        arrays = {k: getattr(self, k) for k in self._STATE + self._effect_state()}
        if self._membrane is not None:
            meta["membrane_step"] = self._membrane_step
        tmp = path + ".tmp"
        with open(tmp, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(meta)), shape_index=self.shape,
                     density=self.scene.particles.density,
                     **{f"shapes.{k}": v for k, v in vars(shapes).items()}, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)

    def _current_effect(self, e):
        """The effect as it acts now (servo targets may have been changed since set-up)."""
        if isinstance(e, WallServo):
            for _, servo in self._servos:
                if servo.wall == e.wall:
                    return servo
        return e

    @staticmethod
    def _wall_spec(w):
        if isinstance(w, LineWall):
            return dict(type="LineWall", point=w.point.tolist(), normal=w.normal.tolist(),
                        friction=w.friction, name=w.name)
        return dict(type="SegmentWall", start=w.start.tolist(), end=w.end.tolist(),
                    thickness=w.thickness, friction=w.friction, name=w.name)

    @classmethod
    def from_checkpoint(cls, path, dt: float | None = None,
                        parallel: bool | None = None) -> "Simulation":
        """Rebuild a simulation from a checkpoint; it continues exactly where it stopped.

        ``dt`` replaces the stored time step (e.g. to recover from an instability).
        """
        with np.load(os.fspath(path), allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            arrays = {k: z[k] for k in z.files}
        if meta.get("format", 1) != cls.CHECKPOINT_FORMAT:
            raise ValueError(f"checkpoint {os.fspath(path)!r}: format {meta.get('format', 1)}, "
                             f"this dembench reads format {cls.CHECKPOINT_FORMAT} only (written "
                             f"by dembench {meta.get('version', '?')}); rerun from the start")
        # The table is restored as stored: re-deriving it would shift the
        # centroids by rounding and break the bitwise continuation.
        shapes = ShapeTable(**{k[7:]: v for k, v in arrays.items() if k.startswith("shapes.")})
        particles = Particles(shapes, arrays["shape_index"], arrays["pos"], arrays["ang"],
                              arrays["vel"], arrays["spin"], arrays["density"])
        walls = []
        for spec, point in zip(meta["walls"], arrays["wall_point"]):
            # where the wall is now, so that the first evaluation sees the true contacts
            spec = dict(spec)
            kind = spec.pop("type")
            if kind == "LineWall":
                walls.append(LineWall(**dict(spec, point=point)))
            else:
                shift = point - np.asarray(spec["start"])
                walls.append(SegmentWall(**dict(spec, start=point,
                                                end=np.asarray(spec["end"]) + shift)))
        scene = Scene(particles, ContactLaw(meta["kn"]), walls,
                      [effect_from_dict(e) for e in meta["effects"]])
        settings = meta["settings"]
        # the stored step may have been set unvalidated (set_time_step(validate=False));
        # build with the default step and put the stored one back as it was
        sim = cls(scene, parallel=parallel, **settings)
        sim.dt = float(meta["dt"])
        for k in cls._STATE + sim._effect_state():
            setattr(sim, k, np.array(arrays[k]))
        if sim._membrane is not None:
            sim._membrane_step = meta["membrane_step"]
        sim.step, sim.time, sim.wall_work = meta["step"], meta["time"], meta["wall_work"]
        sim.wall_friction_work = meta["wall_friction_work"]
        sim.wall_viscous_work = meta["wall_viscous_work"]
        sim._over_critical = meta["over_critical"]
        sim._initial_energy, sim.n_rebuilds = meta["initial_energy"], meta["n_rebuilds"]
        n = sim.n
        lsum = 0.5 * (sim.size[sim._pairs[:, 0]] + sim.size[sim._pairs[:, 1]])
        sim._pair_c = sim.kn / (lsum * lsum)
        sim._csr_start, sim._csr_entry = K.particle_pair_csr(sim._pairs, n)
        sim._wall_start = np.searchsorted(sim._wall_pairs[:, 0], np.arange(n + 1))
        sim._pb.resize(len(sim._pairs))
        sim._wb.resize(len(sim._wall_pairs))
        sim._update_wall_geometry()
        sim._world_geometry(sim.pos, sim.ang, sim.local_vertices, sim.shape_nv, sim.shape,
                        sim.wv, sim.wn, sim.wo)
        kept = {k: getattr(sim, k).copy() for k in
                ("force", "torque", "viscous_force", "local_force", "viscous_loss",
                 "local_loss") + sim._effect_state() if k != "_membrane_chain"}
        sim._evaluate(0.0, initial=True)
        for k, v in kept.items():
            setattr(sim, k, v)
        sim.critical_dt = sim.critical_time_step()
        if dt is not None:
            sim.set_time_step(dt)
        return sim
