"""The simulation: the step assembled from the scene's parts, and the run loop.

A ``Simulation`` is composed of a public ``State`` (``state.py``), the particles'
constants and world geometry (``Bodies``), the walls (``Walls``), the neighbour
list with its contact buffers (``NeighbourList``) and the operations of the
effects the scene names (``effects/``). Order of one step (velocity Verlet,
kick-drift-kick)::

    1. v += dt/2 a(t); x += dt v; world geometry                   (kick_drift;
       the step guard: no vertex may move more than a fraction of its size)
    2. walls move; the Verlet lists are rebuilt when max |dx| + max |dx_wall| > skin/2
    3. pair and wall contact forces at x(t + dt), with the half-step velocities;
       effects' boundary loads (``Operation.loads``: the membrane)
    4. per-particle gather, body forces (gravity, local damping), v += dt/2 a
    5. wall loads and wall work; effects book the step (``account``) and choose
       the next one (``control``: servo walls, wall velocity variants)
    6. instability guards (overlaps, NaN; every TIME_STEP_CHECK_EVERY steps dt
       against the critical step of the current contacts); triggers; checkpoint

Damping forces see the half-step velocity, as is usual for DEM leapfrog schemes;
without damping the scheme is symplectic and time-reversible.
"""

from __future__ import annotations

import contextlib
import os
import sys

import numpy as np

from .._numba import runs_parallel
from ..checks import check_range
from . import kernels as K
from .bodies import Bodies
from .effects import KernelArgs
from .neighbours import NeighbourList
from .scene import ContactLaw, Particles, Scene
from .state import State
from .walls import Walls


class InstabilityError(RuntimeError):
    """The run became unstable; the message names the step and the particles."""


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
        True: the multi-threaded kernels; False: one thread; None (default):
        from ``kernels.ADAPTIVE_MIN_PARTICLES`` particles on and with more than
        one numba thread, the step kernels run on one thread or on all,
        whichever has been faster lately (``dembench._numba.ThreadChoice``), else
        on one thread (``kernels.step_kernels``). All give bitwise identical
        results.

    Attributes
    ----------
    state : State (positions, angles, velocities, spins, forces, torques, time, step)
    thread_choice : ThreadChoice or None, the adaptive choice of threads (``parallel=None``)
    bodies : Bodies;  walls : Walls;  neighbours : NeighbourList
    operations : the effects at work, in the scene's order (``effect()`` finds one)
    kernels : {name: callable} of the kernels of the step loop (``kernels.simulation_kernels``:
        the step kernels in the variant ``parallel`` chose, the neighbour list's, the
        walls' load reduction, the membrane's; not the critical-step check's every
        ``TIME_STEP_CHECK_EVERY`` steps). The simulation, its neighbour list and
        its effects call them through this mapping, so an entry replaced in place by a
        wrapper that calls it (to time or trace the kernels) sees every call; a wrapper
        that sets ``__wrapped__`` to the kernel keeps ``_numba.runs_parallel`` (which the
        neighbour scan follows) answering for the kernel. Restore the entries after.
    """

    TIME_STEP_CHECK_EVERY = 100
    """Steps between checks of the time step against the contact network."""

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
        self.safety_factor = check_range("safety_factor", safety_factor, 0.0, 1.0,
                                         low_open=True)
        self.density_scaling = check_range("density_scaling", density_scaling, 1.0)
        self.guard_overlap_fraction = check_range("guard_overlap_fraction",
                                                  guard_overlap_fraction, 0.0, 1.0,
                                                  low_open=True, high_open=True)
        self.guard_step_fraction = check_range("guard_step_fraction", guard_step_fraction,
                                               0.0, 1.0, low_open=True)
        self.domain = None if domain is None else np.asarray(domain, dtype=np.float64)

        n = p.n
        self.n = n
        self.parallel = parallel
        self.kernels, self.thread_choice = K.simulation_kernels(n, parallel)
        self.state = State.of(p)
        self.bodies = Bodies(p, self.density_scaling)
        self.viscous_loss = np.zeros(n)
        self.local_loss = np.zeros(n)
        self.viscous_force = np.zeros((n, 3))
        self.local_force = np.zeros((n, 3))
        self.wall_work = 0.0
        self.walls_moving = False
        self._over_critical = False
        self.kn = float(scene.contact.normal_stiffness)
        self.walls = Walls(scene.walls)

        self.args = KernelArgs()
        self.operations = [e.attach(self) for e in scene.effects]

        mean_size = float(np.mean(self.bodies.size))
        self.skin = 0.1 * mean_size if skin is None else float(skin)
        if not self.skin > 0.0:
            raise ValueError(f"skin = {skin!r} m: must be > 0")
        self.neighbours = NeighbourList(self.bodies, self.walls, self.kn, self.skin,
                                        runs_parallel(self.kernels["pair_forces"]),
                                        kernels=self.kernels)
        self._stiffness = np.zeros((n, 6))
        self.update_geometry()
        self._rebuild()
        self.evaluate_forces()
        self.critical_dt = self.critical_time_step()
        if dt is None:
            dt = self.safety_factor * self.critical_dt
        dt = float(dt)
        if not (np.isfinite(dt) and 0.0 < dt <= self.critical_dt):
            raise ValueError(f"dt = {dt!r} s: allowed range (0, {self.critical_dt:.6g}] (the "
                             f"critical time step of the particles and their contacts)")
        self.dt = dt
        self.initial_energy = self.mechanical_energy()
        for op in self.operations:
            op.start(self)

    # ------------------------------------------------------------------ parts

    @property
    def step(self) -> int:
        return self.state.step

    @property
    def time(self) -> float:
        return self.state.time

    def effect(self, kind, wall=None):
        """The operation of the named effect (``kind``: class or class name), or None.

        ``wall`` selects among effects that drive walls (name or index).
        """
        name = kind if isinstance(kind, str) else kind.__name__
        k = None if wall is None else self.walls.index(wall)
        for op in self.operations:
            if type(op.effect).__name__ == name and (k is None or getattr(op, "k", None) == k):
                return op
        return None

    def update_geometry(self):
        """Recompute the world vertices and edge planes from the state (after editing it)."""
        b, st = self.bodies, self.state
        self.kernels["world_geometry"](st.positions, st.angles, b.local_vertices, b.shape_nv,
                                       b.shape, b.vertices, b.edge_normals, b.edge_offsets)

    # ------------------------------------------------------------------ the step

    def evaluate_forces(self):
        """Contact and body forces of the current state, without moving anything.

        Forces, torques and the contact buffers are recomputed; velocities are
        kicked by a zero step (unchanged). The tangential springs are not
        advanced. Raises ValueError naming the particles if the state is refused
        (an overlap above the guard, a polygon inside another).
        """
        self._evaluate(0.0, initial=True)

    def _evaluate(self, dt, initial=False):
        st, b, w, nl, a = self.state, self.bodies, self.walls, self.neighbours, self.args
        pb, wb = nl.contacts, nl.wall_contacts
        xi = nl.history.copy() if initial else nl.history
        wxi = nl.wall_history.copy() if initial else nl.wall_history
        k = self.kernels
        bad_pairs = k["pair_forces"](
            nl.pairs, st.positions, st.velocities, st.spins, b.inv_mass, b.radius, b.area,
            b.shape_nv, b.shape, b.vertices, b.edge_normals, b.edge_offsets, nl.pair_c, xi, dt,
            a.friction, a.damping, self.guard_overlap_fraction,
            pb["force"], pb["torque"], pb["point"], pb["normal"], pb["overlap"], pb["chord"],
            pb["energy"], pb["tangential"], pb["damping"], pb["bad"])
        bad_walls = k["wall_forces"](
            nl.wall_pairs, st.positions, st.velocities, st.spins, b.inv_mass, b.area, b.size,
            b.shape_nv, b.shape, b.vertices, b.edge_normals, b.edge_offsets, w.kind,
            w.normal, w.offset, w.velocity, w.vertices, w.nv, w.plane_n, w.plane_o, self.kn,
            wxi, dt, a.wall_friction, a.damping, self.guard_overlap_fraction,
            wb["force"], wb["torque"], wb["point"], wb["normal"], wb["overlap"], wb["chord"],
            wb["energy"], wb["tangential"], wb["damping"], wb["bad"])
        for op in self.operations:
            op.loads(self)
        bad_particles = k["gather_kick"](
            dt, nl.csr_start, nl.csr_entry, pb["force"], pb["torque"], pb["point"],
            pb["damping"], pb["tangential"], nl.wall_start, wb["force"], wb["torque"],
            wb["point"], wb["damping"], wb["tangential"], st.positions, b.mass,
            b.inv_mass, b.inv_inertia, st.velocities, st.spins, st.forces, st.torques,
            self.viscous_force, self.local_force, a.friction_force, self.viscous_loss,
            self.local_loss, a.friction_work, a.gravity, a.local_damping,
            a.external_force, a.external_work)
        if len(w):
            k["reduce_wall_loads"](nl.wall_pairs, wb["force"], len(w), w.load)
        if bad_pairs or bad_walls or bad_particles:
            self._raise_instability(initial)

    def _raise_instability(self, initial):
        nl, st = self.neighbours, self.state
        pb, wb = nl.contacts, nl.wall_contacts
        area = self.bodies.particle_area()
        msgs = []
        bad = np.flatnonzero(pb["bad"])
        if bad.size:
            worst = bad[np.argmax(pb["overlap"][bad] / np.minimum(
                area[nl.pairs[bad, 0]], area[nl.pairs[bad, 1]]))]
            i, j = nl.pairs[worst]
            frac = pb["overlap"][worst] / min(area[i], area[j])
            what = ("one particle lies inside the other"
                    if frac <= self.guard_overlap_fraction else
                    f"limit guard_overlap_fraction = {self.guard_overlap_fraction}")
            msgs.append(f"overlap of particles {i} and {j} is {frac:.3g} of the smaller "
                        f"particle's area ({what}); {bad.size} pair(s) flagged, "
                        f"first pairs {nl.pairs[bad[:5]].tolist()}")
        badw = np.flatnonzero(wb["bad"])
        if badw.size:
            i, w = nl.wall_pairs[badw[0]]
            msgs.append(f"particle {i} overlaps wall {self.walls.names[w]!r} by "
                        f"{wb['overlap'][badw[0]] / area[i]:.3g} of its area "
                        f"(limit {self.guard_overlap_fraction}); {badw.size} such contact(s)")
        nonfinite = np.flatnonzero(~(np.isfinite(st.velocities).all(axis=1)
                                     & np.isfinite(st.spins)))
        if nonfinite.size:
            msgs.append(f"non-finite velocity of particles {nonfinite[:10].tolist()}")
        if initial:
            raise ValueError("initial state refused: " + "; ".join(msgs))
        raise InstabilityError(f"step {st.step}: " + "; ".join(msgs))

    def _rebuild(self):
        pos = self.state.positions
        if self.domain is not None:
            lo, hi = self.domain[:2], self.domain[2:]
            out = np.flatnonzero(np.any((pos < lo) | (pos > hi), axis=1))
            if out.size:
                raise InstabilityError(
                    f"step {self.state.step}: particles {out[:10].tolist()} left the domain "
                    f"{self.domain.tolist()}")
        # the scan and the history carry follow the pair kernel's current choice
        self.neighbours.parallel = runs_parallel(self.kernels["pair_forces"])
        self.neighbours.rebuild(pos)

    def advance(self):
        """One time step (see the module docstring for its order)."""
        choice = self.thread_choice
        if choice is None:
            self._step()
            return
        choice.start_step()
        try:
            self._step()
        except BaseException:
            choice.abort_step()
            raise
        choice.end_step()

    def _step(self):
        dt = self.dt
        st, b, a, nl = self.state, self.bodies, self.args, self.neighbours
        n_fast = self.kernels["kick_drift"](
            dt, st.positions, st.angles, st.velocities, st.spins, st.forces, st.torques,
            b.inv_mass, b.inv_inertia, self.viscous_force, self.local_force, a.friction_force,
            self.viscous_loss, self.local_loss, a.friction_work, a.external_force,
            a.external_work, nl.reference_positions, nl.displacement2, b.local_vertices,
            b.shape_nv, b.shape, b.vertices, b.edge_normals, b.edge_offsets, b.radius, b.size,
            self.guard_step_fraction)
        if n_fast:
            self._raise_too_fast(n_fast)
        walls = self.walls
        if len(walls):
            self.walls_moving = bool(walls.move(dt).any())
        if nl.needs_rebuild():
            self._rebuild()
        st.step += 1
        st.time += dt
        self._evaluate(dt)
        if len(walls):
            # Power delivered by the walls to the particles over this step.
            self.wall_work -= dt * float(np.sum(walls.load * walls.velocity))
            for op in self.operations:
                op.account(self)
        for op in self.operations:
            op.control(self)
        if st.step % self.TIME_STEP_CHECK_EVERY == 0:
            self._check_time_step()

    def wall_share(self, part):
        """dt * sum over wall contacts of F_part . v_wall, J/m (F on the particle).

        ``part`` : "tangential" or "damping", the part of the contact force.
        """
        nl, w = self.neighbours, self.walls
        self.kernels["reduce_wall_loads"](nl.wall_pairs, nl.wall_contacts[part], len(w),
                                          w.part_load)
        return -self.dt * float(np.sum(w.part_load * w.velocity))

    def _raise_too_fast(self, n_fast):
        st, b = self.state, self.bodies
        with np.errstate(invalid="ignore"):
            reach = self.dt * (np.hypot(st.velocities[:, 0], st.velocities[:, 1])
                               + np.abs(st.spins) * b.radius) / b.size
        i = int(np.argmax(np.where(np.isfinite(reach), reach, np.inf)))
        raise InstabilityError(
            f"step {st.step + 1}: particle {i} moves {reach[i]:.3g} of its size in one step "
            f"(limit guard_step_fraction = {self.guard_step_fraction}; {n_fast} such "
            f"particle(s)): contacts could be crossed between steps; reduce dt or the speeds")

    def set_servo_target(self, wall, target_force: float):
        """Change the target force (N/m) of the ``WallServo`` driving ``wall``."""
        op = self.effect("WallServo", wall)
        if op is None:
            raise ValueError(f"wall {self.walls.names[self.walls.index(wall)]!r} has no "
                             f"WallServo")
        op.target_force = target_force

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
            checkpoint_every: int | None = None, progress: bool | None = None, until=None):
        """Advance ``n_steps`` steps, or fewer if ``until`` fires.

        Parameters
        ----------
        n_steps : int >= 0
        triggers : iterable of Trigger, called after the steps they fire on
        checkpoint, checkpoint_every : write a checkpoint file every so many steps
            (atomically: a crash leaves the previous one intact) and at the end
        progress : tqdm bar; None shows it only on a terminal and for long runs
        until : a trigger (``triggers.When(...)``, ``At``...); the run stops after
            the first step at which it fires (after that step's triggers)

        Returns the simulation. With a ``thread_choice`` the triggers run on numba's
        thread count of the way the last step ran (one thread while one thread is
        chosen), and the count from before the run is restored when it ends
        (``ThreadChoice.holding``).
        """
        n_steps = check_range("n_steps", n_steps, 0, integer=True)
        if checkpoint_every is not None:
            checkpoint_every = check_range("checkpoint_every", checkpoint_every, 1,
                                           integer=True)
        triggers = list(triggers)
        bar = None
        if progress or (progress is None and n_steps >= 2000 and sys.stderr.isatty()):
            from tqdm import tqdm
            bar = tqdm(total=n_steps, unit="step", mininterval=0.5)
        # the one-thread way keeps its thread count from step to step (and for the
        # triggers between them) instead of setting and restoring it around each step
        held = self.thread_choice.holding() if self.thread_choice else contextlib.nullcontext()
        try:
            with held:
                for _ in range(n_steps):
                    self.advance()
                    for t in triggers:
                        t(self)
                    if checkpoint is not None and checkpoint_every and \
                            self.state.step % checkpoint_every == 0:
                        self.save_checkpoint(checkpoint)
                    if bar is not None:
                        bar.update(1)
                    if until is not None and until(self):
                        break
        finally:
            if bar is not None:
                bar.close()
        if checkpoint is not None:
            self.save_checkpoint(checkpoint)
        return self

    # ------------------------------------------------------------------ time step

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
        b = self.bodies
        edge = b.shapes.max_edge[b.shape]
        k = self.kn * (edge / b.size) ** 2
        k = np.maximum(k, self._loaded_kt())
        omega2 = np.maximum(2.0 * k * (b.inv_mass + b.radius ** 2 * b.inv_inertia),
                            self.network_omega2())
        self._stiffest = int(np.argmax(omega2))
        # Dashpots fed with half-step velocities lower the leapfrog's limit from
        # omega dt = 2 to 2 (sqrt(1 + zeta^2) - zeta) (central differences).
        zeta = 0.0 if self.args.damping is None else float(self.args.damping[0])
        return float(2.0 * (np.sqrt(1.0 + zeta * zeta) - zeta) / np.sqrt(omega2[self._stiffest]))

    def _loaded_kt(self) -> float:
        """k_t, or 0 when no tangential spring can carry a load (no friction, or mu = 0)."""
        f, fw = self.args.friction, self.args.wall_friction
        if f is None or not (f[0] > 0.0 or np.any(fw[:, 0] > 0.0)):
            return 0.0
        return float(f[1])

    def network_omega2(self) -> np.ndarray:
        """Largest eigenvalue (N,) of M_i^-1 A_i over the current contacts, 1/s^2."""
        nl, b, a = self.neighbours, self.bodies, self._stiffness
        pb, wb = nl.contacts, nl.wall_contacts
        K.network_stiffness(nl.pairs, nl.pair_c, pb["chord"], pb["point"], pb["normal"],
                            nl.wall_pairs, wb["chord"], wb["point"], wb["normal"],
                            self.state.positions, b.size, self.kn, self._loaded_kt(), a)
        out = np.empty(self.n)
        K.largest_scaled_eigenvalues(a, b.inv_mass, b.inv_inertia, out)
        return out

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
            z = self.neighbours.contacts_of(i)
            raise InstabilityError(
                f"step {self.state.step}: time step {self.dt:.4g} s is "
                f"{self.dt / self.critical_dt:.3g} x the critical step {self.critical_dt:.4g} s"
                f" of the current contacts, set by particle {i} ({z} contacts); resume from a "
                f"checkpoint with a smaller dt (e.g. dt={self.safety_factor * self.critical_dt:.4g}"
                f", {self.safety_factor} x critical)")

    # ------------------------------------------------------------------ observables

    def mechanical_energy(self) -> float:
        """Kinetic + elastic + gravitational energy + booked losses - work done on the
        particles, J/m: constant up to the integrator's error (``balance_error``)."""
        e = self.energy(_with_balance=False)
        return (e["kinetic"] + e["elastic"] + e["gravitational"] + e["friction_loss"]
                + e["viscous_loss"] + e["local_damping_loss"] - e["wall_work"]
                - e["boundary_work"])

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
        b, st, nl = self.bodies, self.state, self.neighbours
        m_in = 1.0 / b.inv_mass
        i_in = 1.0 / b.inv_inertia
        kt_ = 0.5 * float(np.sum(m_in * np.sum(st.velocities ** 2, axis=1)))
        kr_ = 0.5 * float(np.sum(i_in * st.spins ** 2))
        en = float(np.sum(nl.contacts["energy"])) + float(np.sum(nl.wall_contacts["energy"]))
        terms = dict(elastic_tangential=0.0, friction_loss=0.0, gravitational=0.0,
                     boundary_work=0.0, wall_viscous_work=0.0)
        for op in self.operations:
            terms.update(op.energy(self))
        et = terms["elastic_tangential"]
        out = dict(kinetic_translation=kt_, kinetic_rotation=kr_, kinetic=kt_ + kr_,
                   elastic_normal=en, elastic_tangential=et, elastic=en + et,
                   gravitational=terms["gravitational"], friction_loss=terms["friction_loss"],
                   viscous_loss=float(np.sum(self.viscous_loss)) + terms["wall_viscous_work"],
                   local_damping_loss=float(np.sum(self.local_loss)), wall_work=self.wall_work,
                   boundary_work=terms["boundary_work"])
        if _with_balance:
            out["balance_error"] = self.mechanical_energy() - self.initial_energy
        return out

    def contacts(self) -> dict:
        """Touching contacts as arrays (see docs/data-model.md), pairs first, then walls."""
        nl = self.neighbours
        pb, wb = nl.contacts, nl.wall_contacts
        on = np.flatnonzero(pb["overlap"] > 0.0)
        won = np.flatnonzero(wb["overlap"] > 0.0)
        wp = nl.wall_pairs[won]
        return dict(
            contact_i=np.concatenate([nl.pairs[on, 0], wp[:, 0]]),
            contact_j=np.concatenate([nl.pairs[on, 1], -1 - wp[:, 1]]),
            contact_point=np.concatenate([pb["point"][on], wb["point"][won]]),
            contact_normal=np.concatenate([pb["normal"][on], -wb["normal"][won]]),
            contact_force=np.concatenate([pb["force"][on], -wb["force"][won]]),
            contact_overlap=np.concatenate([pb["overlap"][on], wb["overlap"][won]]),
        )

    def kinetic_energies(self) -> np.ndarray:
        """(N,) kinetic energy of each particle, translation and rotation, J/m."""
        b, st = self.bodies, self.state
        return 0.5 * (np.sum(st.velocities ** 2, axis=1) / b.inv_mass
                      + st.spins ** 2 / b.inv_inertia)

    def coordination_number(self) -> float:
        """Mean number of particle-particle contacts per particle."""
        return 2.0 * float(np.count_nonzero(self.neighbours.contacts["overlap"] > 0.0)) / self.n

    ARRAY_PARTS = ("particles", "pairs", "pair_contacts", "walls", "effects", "other", "scene")
    """The parts of ``arrays()``, in its order."""

    def arrays(self) -> dict:
        """Every numpy array the simulation holds, by part: {part: {name: array}}.

        particles : the state, the bodies' per-particle constants and world
            geometry, the step's per-particle work arrays and the neighbour
            list's per-particle arrays (reference positions, displacements, csr
            starts)
        pairs : the pair list: pairs, keys, tangential history, coefficients, csr
            entries
        pair_contacts : the pair contact buffers (``neighbours.contacts``, at capacity)
        walls : the walls' arrays, the wall-contact list and buffers, the list's
            reference wall points
        effects : the effects' kernel arguments and state (friction force and work,
            boundary loads, the membrane's chain ...)
        other : the bodies' copies of the shape table, the scene's shape table, the
            domain
        scene : the input ``Particles`` the scene holds

        The same buffer may appear in two parts (the bodies' density is the
        scene's); ``nbytes_by_part`` counts it once.
        """
        b, nl, p = self.bodies, self.neighbours, self.scene.particles
        shape_copies = ("local_vertices", "shape_nv", "area")
        pair_names = ("pairs", "keys", "history", "pair_c", "csr_entry")
        own = {k.lstrip("_"): v for k, v in vars(self).items() if isinstance(v, np.ndarray)}
        listed = {k: v for k, v in vars(nl).items() if isinstance(v, np.ndarray)}
        out = {part: {} for part in self.ARRAY_PARTS}
        out["particles"].update({k: v for k, v in own.items() if k != "domain"})
        out["particles"].update({f"state.{k}": v for k, v in vars(self.state).items()
                                 if isinstance(v, np.ndarray)})
        for k, v in vars(b).items():
            if isinstance(v, np.ndarray):
                out["other" if k in shape_copies else "particles"][f"bodies.{k}"] = v
        for k, v in listed.items():
            part = "walls" if k.startswith(("wall", "reference_wall")) else \
                "pairs" if k in pair_names else "particles"
            out[part][f"neighbours.{k}"] = v
        out["pair_contacts"].update({f"neighbours.contacts.{k}": v
                                     for k, v in nl.contacts.arrays.items()})
        out["walls"].update({f"walls.{k}": v for k, v in vars(self.walls).items()
                             if isinstance(v, np.ndarray)})
        out["walls"].update({f"neighbours.wall_contacts.{k}": v
                             for k, v in nl.wall_contacts.arrays.items()})
        a = self.args
        out["effects"].update({f"args.{k}": getattr(a, k) for k in a.NAMES
                               if isinstance(getattr(a, k), np.ndarray)})
        for op in self.operations:
            out["effects"].update({f"{type(op.effect).__name__}.{k.lstrip('_')}": v
                                   for k, v in op.state().items() if isinstance(v, np.ndarray)})
        if "domain" in own:
            out["other"]["domain"] = own["domain"]
        out["other"].update({f"scene.shapes.{k}": v for k, v in vars(p.shapes).items()
                             if isinstance(v, np.ndarray)})
        out["scene"].update({f"scene.particles.{k}": v for k, v in vars(p).items()
                             if isinstance(v, np.ndarray)})
        return out

    def nbytes_by_part(self) -> dict:
        """{part: bytes} of the arrays of ``arrays()``, every memory buffer counted once.

        A view counts as the array it views; a buffer held by two parts counts in
        the first (in ``ARRAY_PARTS`` order). A part whose arrays were all counted
        before is left out.
        """
        seen, out = set(), {}
        for part, arrays in self.arrays().items():
            for a in arrays.values():
                while isinstance(a.base, np.ndarray):
                    a = a.base
                if id(a) not in seen:
                    seen.add(id(a))
                    out[part] = out.get(part, 0) + int(a.nbytes)
        return out

    def wall_force(self, wall) -> np.ndarray:
        """Force (2,) that the particles exert on ``wall`` (index or name), N/m."""
        return self.walls.force(wall)

    # ------------------------------------------------------------------ checkpoints

    def checkpoint_state(self):
        """(arrays, meta) that a checkpoint keeps (``dembench.io.checkpoint`` writes them)."""
        st, w, nl = self.state, self.walls, self.neighbours
        arrays = dict(pos=st.positions, ang=st.angles, vel=st.velocities, spin=st.spins,
                      force=st.forces, torque=st.torques, viscous_force=self.viscous_force,
                      local_force=self.local_force, viscous_loss=self.viscous_loss,
                      local_loss=self.local_loss, _pairs=nl.pairs, _pair_keys=nl.keys,
                      _xi=nl.history, _wall_pairs=nl.wall_pairs, _wall_keys=nl.wall_keys,
                      _wall_xi=nl.wall_history, _ref_pos=nl.reference_positions,
                      _wall_ref=nl.reference_wall_points, wall_point=w.point,
                      wall_velocity=w.velocity, wall_displacement=w.displacement,
                      _wall_box0=w.box0)
        meta = dict(step=st.step, time=st.time, dt=self.dt, wall_work=self.wall_work,
                    over_critical=self._over_critical, initial_energy=self.initial_energy,
                    n_rebuilds=nl.n_rebuilds)
        for op in self.operations:
            arrays.update(op.state())
            meta.update(op.meta())
        return arrays, meta

    def settings(self) -> dict:
        """The constructor's keyword arguments that a rebuilt simulation needs."""
        return dict(safety_factor=self.safety_factor, skin=self.skin,
                    density_scaling=self.density_scaling,
                    guard_overlap_fraction=self.guard_overlap_fraction,
                    guard_step_fraction=self.guard_step_fraction,
                    domain=None if self.domain is None else self.domain.tolist())

    def restore(self, arrays, meta):
        """Continue from ``checkpoint_state()`` of a simulation of the same scene.

        The stored particle forces (and the effects' arrays) are kept: the first
        step after a restore is the step the stored run would have taken.
        """
        st, w, nl = self.state, self.walls, self.neighbours
        for name, key in (("positions", "pos"), ("angles", "ang"), ("velocities", "vel"),
                          ("spins", "spin"), ("forces", "force"), ("torques", "torque")):
            getattr(st, name)[...] = arrays[key]
        for k in ("viscous_force", "local_force", "viscous_loss", "local_loss"):
            getattr(self, k)[...] = arrays[k]
        for name in ("point", "velocity", "displacement"):
            getattr(w, name)[...] = arrays["wall_" + name]
        w.box0[...] = arrays["_wall_box0"]
        for op in self.operations:
            op.restore(arrays, meta)
        self.dt = float(meta["dt"])
        st.step, st.time, self.wall_work = meta["step"], meta["time"], meta["wall_work"]
        self._over_critical = meta["over_critical"]
        self.initial_energy = meta["initial_energy"]
        nl.restore(*(np.array(arrays[k]) for k in ("_pairs", "_pair_keys", "_xi", "_wall_pairs",
                                                   "_wall_keys", "_wall_xi", "_ref_pos",
                                                   "_wall_ref")))
        nl.n_rebuilds = meta["n_rebuilds"]
        w.update_geometry()
        self.update_geometry()
        # the contact buffers are evaluated again; what the stored run carries into
        # its next step is kept as stored
        kept = [st.forces, st.torques, self.viscous_force, self.local_force, self.viscous_loss,
                self.local_loss] + [v for op in self.operations for v in op.state().values()]
        saved = [v.copy() for v in kept]
        self.evaluate_forces()
        for v, s in zip(kept, saved):
            v[...] = s
        self.critical_dt = self.critical_time_step()
        for op in self.operations:
            op.start(self)

    def save_checkpoint(self, path):
        """Write the full state to ``path`` (.npz) atomically (``dembench.io.checkpoint``)."""
        from ..io.checkpoint import save_checkpoint
        save_checkpoint(self, path)

    @classmethod
    def from_checkpoint(cls, path, dt: float | None = None, parallel: bool | None = None,
                        skin: float | None = None) -> "Simulation":
        """Rebuild a simulation from a checkpoint; it continues exactly where it stopped.

        ``dt`` replaces the stored time step (e.g. to recover from an instability),
        ``skin`` the Verlet skin (m; see ``dembench.io.checkpoint.load_checkpoint``).
        """
        from ..io.checkpoint import load_checkpoint
        return load_checkpoint(path, dt=dt, parallel=parallel, skin=skin)
