"""Hard cases for the engine's numerical stability (issue 5).

``python -m dembench.stability`` runs every case at full size and prints a table
(case, measure, value, bound, pass, [note]); it exits with status 1 if any row
fails. ``--quick`` runs the reduced versions the test suite uses
(tests/stability). ``--case WORD`` runs only the cases whose function name
contains WORD (repeatable).

Every case is a ``Case``: a scene built by ``make(parallel)``, run for a fixed
number of steps and observed every ``every`` steps. Besides its own measures,
each case checks that

* the run completes with no ``InstabilityError`` and a finite state (the
  high-speed impact and k_n / sigma0 = 10 admit a clean stop by the guard);
* the largest overlap, as a fraction of the smaller particle's area, stays
  below a stated bound (derived per case: from the energy available, from the
  documented overlap-stress scaling, or from a static estimate);
* no particle leaves the domain (``Simulation(domain=...)``, and a final check);
* no energy is created, in two ways: the mechanical energy K + E_el + E_grav
  minus the work done by walls and boundaries never rises above its initial
  value by more than a tolerance times a stated energy scale (dissipation only
  lowers it), and ``energy()["balance_error"]`` (the same plus the booked
  losses) stays within the same tolerance of zero on both sides, which also
  tests the bookkeeping (a negative error is a loss booked that did not happen);
* the result does not depend on the thread count: a window of ``det_steps``
  steps is resumed from a checkpoint of the serial run and run again with the
  serial kernels (a control of the round trip) and with the parallel kernels
  forced (``parallel=True``) at ``numba.set_num_threads(1)`` and ``(2)``; every
  entry of positions, angles, velocities, spins, tangential history, wall
  positions and energy totals must be bitwise equal to the serial run's.

The bounds, the reasons for them and the measured table: docs/stability.md.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
from dataclasses import dataclass, field
from typing import Callable

import numba
import numpy as np

from .engine import (ContactDamping, ContactFriction, ContactLaw, Gravity, InstabilityError,
                     LineWall, LocalDamping, Particles, Scene, SegmentWall, Simulation, Trigger,
                     WallServo)
from .geometry import ShapeTable, pentagon
from .packing import lattice_box, shapes_in_box

from .verify import DENSITY, G, KN, SIZE  # the standard pentagon of the verification cases


# --------------------------------------------------------------------------- result rows

@dataclass
class Row:
    case: str
    measure: str
    value: float
    bound: float
    passed: bool
    note: str = ""


def window(quick):
    """Length of the thread-comparison window, steps (2 threads are slow on a busy machine)."""
    return 100 if quick else 3000


def upper(case, measure, value, bound, note=""):
    """A row that passes when ``value <= bound`` (and is finite)."""
    value = float(value)
    return Row(case, measure, value, float(bound), bool(np.isfinite(value) and value <= bound),
               note)


# --------------------------------------------------------------------------- observation

def overlap_fraction(sim) -> float:
    """Largest overlap / area of the smaller particle (walls: the particle's area)."""
    c = sim.contacts()
    if not c["contact_i"].size:
        return 0.0
    area = sim.area[sim.shape]
    ai = area[c["contact_i"]]
    j = c["contact_j"]
    aj = np.where(j >= 0, area[np.maximum(j, 0)], np.inf)
    return float(np.max(c["contact_overlap"] / np.minimum(ai, aj)))


def state_vector(sim) -> np.ndarray:
    """Everything a bitwise comparison of two runs looks at."""
    e = sim.energy()
    return np.concatenate([sim.pos.ravel(), sim.ang, sim.vel.ravel(), sim.spin, sim.neighbours.history,
                           sim.neighbours.wall_history, sim.wall_point.ravel(),
                           [e["kinetic"], e["elastic"], e["friction_loss"], e["viscous_loss"],
                            e["local_damping_loss"], e["wall_work"]]])


class Monitor:
    """Trigger callback recording the worst overlap and the largest energy balance error."""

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


def outside(sim, domain) -> int:
    lo, hi = np.asarray(domain[:2]), np.asarray(domain[2:])
    return int(np.count_nonzero(np.any((sim.pos < lo) | (sim.pos > hi), axis=1)))


def nonfinite(sim) -> int:
    return int(np.count_nonzero(~np.isfinite(np.concatenate(
        [sim.pos.ravel(), sim.ang, sim.vel.ravel(), sim.spin]))))


# --------------------------------------------------------------------------- the harness

@dataclass
class Case:
    """One stability run.

    make(parallel) returns (simulation, list of Trigger that drive it, e.g. servo
    targets); it must build the same scene every time. ``energy_scale(sim)``,
    evaluated at the end of the serial run, is the energy the balance error is
    measured against (J/m).
    """

    name: str
    make: Callable
    steps: int
    domain: tuple
    energy_scale: Callable
    energy_bound: float
    overlap_bound: float
    overlap_note: str = ""
    energy_note: str = ""
    every: int = 1
    det_steps: int | None = None       # length of the thread-comparison window
    det_start: int | None = None       # its first step; default: the last det_steps steps
    allow_guard_stop: bool = False
    extra: Callable | None = None      # extra(sim, monitor) -> list[Row]
    observers: list = field(default_factory=list)   # Triggers of the serial run only
    # on_resume(sim) after Simulation.from_checkpoint: re-applies what a checkpoint did
    # not keep (servo targets, before the fix of D4 in ec48987; now a no-op check)
    on_resume: Callable | None = None
    det_align: int = 1                 # the window starts on a multiple of this step
    results: dict = field(default_factory=dict)


def _mechanical(sim) -> float:
    """Kinetic + elastic + gravitational energy minus the work done on the particles, J/m."""
    e = sim.energy()
    return (e["kinetic"] + e["elastic"] + e["gravitational"] - e["wall_work"]
            - e.get("boundary_work", 0.0))


def _run_window(path, steps, triggers, parallel, threads, on_resume=None):
    """Resume ``path`` and run ``steps``; returns (state vector, error message or '')."""
    before = numba.get_num_threads()
    try:
        if threads is not None:
            numba.set_num_threads(threads)
        sim = Simulation.from_checkpoint(path, parallel=parallel)
        if on_resume is not None:
            on_resume(sim)
        try:
            sim.run(steps, triggers=triggers, progress=False)
            msg = ""
        except InstabilityError as err:
            msg = str(err)
        return state_vector(sim), msg
    finally:
        numba.set_num_threads(before)


def compare_threads(path, steps, triggers, reference, reference_error="", threads=(1, 2),
                    on_resume=None, start=0):
    """Bitwise comparison of runs resumed from a checkpoint against the serial run.

    Runs the serial kernels once more (a control of the checkpoint round trip)
    and the parallel kernels with each thread count. Returns (number of
    differing entries summed over the runs, note).
    """
    available = numba.config.NUMBA_NUM_THREADS
    runs = [("serial restart", False, None)] + [(f"{t} thread{'s' if t > 1 else ''}", True, t)
                                                  for t in threads if t <= available]
    diffs = 0
    parts = []
    for label, parallel, t in runs:
        s, msg = _run_window(path, steps, triggers, parallel, t, on_resume)
        d = max(s.size, reference.size) if s.shape != reference.shape else \
            int(np.count_nonzero(s != reference))
        if msg != reference_error:
            d += 1
        diffs += d
        parts.append(f"{label}: {d}")
    missing = [t for t in threads if t > available]
    note = f"steps {start}-{start + steps}; " + ", ".join(parts) + (
        f"; threads {missing} unavailable (NUMBA_NUM_THREADS={available})" if missing else "")
    return diffs, note


def run_case(case: Case) -> list:
    rows = []
    sim, triggers = case.make(False)
    mon = Monitor()
    det_steps = case.steps if case.det_steps is None else min(case.det_steps, case.steps)
    start = case.steps - det_steps if case.det_start is None else case.det_start
    start -= start % case.det_align
    reference = {}
    tmp = tempfile.TemporaryDirectory()
    path = os.path.join(tmp.name, "window.npz")
    mech0 = _mechanical(sim)
    gained = {"max": 0.0}

    def watch(s):
        mon(s)
        gained["max"] = max(gained["max"], _mechanical(s) - mech0)

    rolling = os.path.join(tmp.name, "rolling.npz")
    roll_every = case.det_align * -(-det_steps // case.det_align)
    rolled = {}

    def save(s):
        if s.step == start:
            s.save_checkpoint(path)
        if s.step == start + det_steps:
            reference["state"] = state_vector(s)
        if case.allow_guard_stop and s.step % roll_every == 0:
            s.save_checkpoint(rolling)
            rolled["step"] = s.step

    error = None
    t0 = time.perf_counter()
    try:
        watch(sim)
        if start == 0:
            sim.save_checkpoint(path)
        extra_triggers = [Trigger(1, save)]
        sim.run(case.steps, triggers=list(triggers) + [Trigger(case.every, watch)]
                + extra_triggers + list(case.observers), progress=False)
    except InstabilityError as err:
        error = err
    wall = time.perf_counter() - t0
    case.results.update(sim=sim, monitor=mon, error=error, seconds=wall)
    name = case.name
    if error is None:
        rows.append(upper(name, f"instability errors in {case.steps} steps", 0, 0,
                          f"{wall:.1f} s"))
    elif not case.allow_guard_stop:
        rows.append(upper(name, f"instability errors in {case.steps} steps", 1, 0,
                          str(error)[:200]))
    rows.append(upper(name, "non-finite state entries", nonfinite(sim), 0))
    bound = case.overlap_bound(sim) if callable(case.overlap_bound) else case.overlap_bound
    rows.append(upper(name, "max overlap / smaller particle area", mon.max_overlap,
                      bound, case.overlap_note))
    rows.append(upper(name, "particles outside the domain", outside(sim, case.domain), 0))
    scale = float(case.energy_scale(sim))
    rows.append(upper(name, "energy gained: max (K + E_el + E_g - W_in) - initial, / scale",
                      gained["max"] / scale, case.energy_bound, case.energy_note))
    # both signs: a positive error is energy created, a negative one losses booked
    # that did not happen (over-counted friction or damping)
    worst = max(mon.max_balance, -mon.min_balance)
    worst = worst / scale if np.isfinite(worst) else np.inf
    rows.append(upper(name, "energy balance error: max |balance_error| / scale", worst,
                      case.energy_bound, f"min {mon.min_balance / scale:.2g}, "
                                         f"max {mon.max_balance / scale:.2g}"))
    if case.extra is not None:
        rows.extend(case.extra(sim, mon))
    window_steps, window_error = det_steps, ""
    if error is not None and "state" not in reference:
        # stopped before the end of the window: compare up to the stop, error included
        if start > 0 and "step" in rolled:
            path = rolling
            start = rolled["step"]
        if start == 0 or path == rolling:
            reference["state"] = state_vector(sim)
            window_steps = case.steps      # run() stops at the same error
            window_error = str(error)
    if os.path.exists(path) and "state" in reference:
        diffs, note = compare_threads(path, window_steps, list(triggers), reference["state"],
                                      window_error, on_resume=case.on_resume, start=start)
        if window_error:
            note = f"from step {start} to the stop at step {sim.step}; " + note.split("; ", 1)[1]
        rows.append(upper(name, "entries differing from serial (parallel, 1 and 2 threads)",
                          diffs, 0, note))
    else:
        rows.append(upper(name, "entries differing from serial (parallel, 1 and 2 threads)",
                          np.inf, 0, "the run stopped before the comparison window"))
    tmp.cleanup()
    return rows


# --------------------------------------------------------------------------- building blocks

def _inradius(poly):
    e = np.roll(poly, -1, axis=0) - poly
    n = np.column_stack([e[:, 1], -e[:, 0]]) / np.hypot(e[:, 0], e[:, 1])[:, None]
    return float(np.min(np.sum(n * poly, axis=1)))


def _coefficient(size_a, size_b=None):
    """c = k_n / L^2 of the potential U = c S^2 / 2 (L the mean equivalent diameter)."""
    l_ = size_a if size_b is None else 0.5 * (size_a + size_b)
    return KN / (l_ * l_)


def energy_overlap_bound(energy, c, area):
    """Largest overlap a contact can reach with ``energy`` available: c S^2 / 2 <= E."""
    return float(np.sqrt(2.0 * energy / c) / area)


def short_edge_pentagon(size, short=1e-3, rng=None):
    """An irregular convex pentagon with one edge of ``short`` times ``size``.

    Four vertices at irregular angles on a circle, and a fifth one on the circle
    so close to the first that their edge is ``short * size`` long.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    gaps = rng.uniform(0.7, 1.3, 4)
    a = np.concatenate([[0.0], np.cumsum(gaps / gaps.sum() * 2.0 * np.pi)[:3]])
    scale = size
    for _ in range(3):
        dphi = 2.0 * np.arcsin(0.5 * short * size / scale)
        ang = np.concatenate([[-dphi], a])
        v = np.column_stack([np.cos(ang), np.sin(ang)])
        area = 0.5 * abs(np.sum(v[:, 0] * np.roll(v[:, 1], -1) - np.roll(v[:, 0], -1) * v[:, 1]))
        scale = size / np.sqrt(4.0 * area / np.pi)
    return scale * v


def box_of(shapes, n, spacing=1.05, width=None, seed=0, speed=0.0, gap=0.05):
    """Particles of a shape table on a triangular lattice in a box of four line walls."""
    return shapes_in_box(shapes, n, np.random.default_rng(seed), spacing=spacing, width=width,
                         density=DENSITY, wall_gap=gap, speed=speed)


def box_domain(walls, margin):
    """(xmin, ymin, xmax, ymax) of a box of four line walls, widened by ``margin``."""
    byname = {w.name: w for w in walls}
    ymin = byname["bottom"].point[1] if "bottom" in byname else -np.inf
    ymax = byname["top"].point[1] if "top" in byname else np.inf
    xmin = byname["left"].point[0] if "left" in byname else -np.inf
    xmax = byname["right"].point[0] if "right" in byname else np.inf
    return (xmin - margin, ymin - margin, xmax + margin, ymax + margin)


# --------------------------------------------------------------------------- servo packing

def precompress(particles, walls, kn, pressure, friction=0.3, strain=0.01, relax=300,
                max_stages=120, z_stop=3.0, safety_factor=0.2, halve=False):
    """Affine compression of a loose box towards jamming, stage by stage.

    Positions and the four walls are scaled towards the box centre by
    (1 - e) and relaxed for ``relax`` steps (friction, local damping, fixed
    walls), with e = strain (1 - z / z_stop), at least strain / 10, z the
    coordination number. With ``halve``, a stage that leaves a wall stress
    above ``pressure`` while z > 1 (a contact network, not a collision in the
    gas) is undone and retried with half the strain. Without it a stiff packing
    ends over-compressed (up to ~30 sigma0 at k_n / sigma0 = 1e6), which the
    servo walls then relax at their largest speed.
    Stops when z exceeds ``z_stop`` or the stage strain falls below 1e-5. This
    skips the slow travel of servo walls through a loose lattice (the idea of
    the ``precompress`` option being added to ``dembench.packing.compressed_box``).
    Serial and deterministic. Returns (particles at rest, walls, stages).
    """
    pos, ang = particles.positions.copy(), particles.angles.copy()
    points = np.array([w.point for w in walls])
    names = [w.name for w in walls]
    normals = [w.normal for w in walls]

    def walls_at(q):
        return [LineWall(q[k], normals[k], name=names[k]) for k in range(4)]

    z = 0.0
    halving = 1.0
    stage = 0
    for stage in range(1, max_stages + 1):
        e = halving * strain * min(max(1.0 - z / z_stop, 0.1), 1.0)
        if e < 1e-5:
            break
        centre = 0.5 * np.array([points[3, 0] + points[1, 0], points[0, 1] + points[2, 1]])
        trial_pos = centre + (1.0 - e) * (pos - centre)
        trial_points = centre + (1.0 - e) * (points - centre)
        sim = Simulation(Scene(Particles(particles.shapes, particles.shape_index, trial_pos, ang,
                                         density=particles.density), ContactLaw(kn),
                               walls_at(trial_points),
                               [ContactFriction(friction), LocalDamping(0.7)]),
                         safety_factor=safety_factor, parallel=False,
                         guard_overlap_fraction=0.5)
        sim.run(relax, progress=False)
        w = trial_points[1, 0] - trial_points[3, 0]
        h = trial_points[2, 1] - trial_points[0, 1]
        stress = max(sim.wall_force("top")[1] / w, sim.wall_force("right")[0] / h)
        z_trial = sim.coordination_number()
        if halve and stress > pressure and z_trial > 1.0:
            halving *= 0.5
            continue
        pos, ang, points, z = sim.pos.copy(), sim.ang.copy(), trial_points, z_trial
        if z > z_stop:
            break
    return (Particles(particles.shapes, particles.shape_index, pos, ang,
                      density=particles.density), walls_at(points), stage)


@dataclass
class ServoPacking:
    """A lattice of pentagons pre-compressed near jamming, then servo walls (top, right).

    Like ``dembench.packing.compressed_box``, but as a ``make(parallel)`` for the
    harness: a fixed number of steps, servo targets following the box size every
    ``check_every`` steps through a trigger, so that a serial and a parallel
    run take exactly the same path.

    The servo speed at a force error of 100 % is ``min(wall_speed, servo_gain *
    sigma0 / k_n)`` sizes per step. A wall pressing face contacts (stiffness
    ~0.5 k_n each, one per size of wall) sees dF/dx ~ 0.5 k_n w / size, so a
    proportional servo is stable only below ~4 sigma0 / k_n sizes per step at
    100 % error; vertex contacts are softer, so the compression is slower than
    that bound suggests. ``compressed_box``'s fixed 2e-4 sizes per step is above
    it for k_n / sigma0 > 2e4 (the walls then oscillate). ``servo_gain = 1``:
    measured stable and converging for k_n / sigma0 = 1e2 ... 1e6 (slowly at 1e6).
    """

    n: int
    pressure: float
    kn: float
    friction: float = 0.3
    size_spread: float = 0.2
    seed: int = 0
    safety_factor: float = 0.2
    stiffness_ratio: float = 0.5   # k_t / k_n of the servo phase
    wall_speed: float = 2e-4       # particle sizes per step, largest servo speed
    servo_gain: float = 1.0
    check_every: int = 200
    spacing: float = 1.02
    guard: float = 0.25
    _start: tuple = None

    def scene(self):
        if self._start is None:
            particles, walls = lattice_box(self.n, SIZE, spacing=self.spacing,
                                           size_spread=self.size_spread, seed=self.seed)
            particles, walls, stages = precompress(particles, walls, self.kn, self.pressure,
                                                   self.friction)
            self._start = (particles, walls, stages)
        return self._start[0], self._start[1]

    def make(self, parallel):
        particles, walls = self.scene()
        probe = Simulation(Scene(particles, ContactLaw(self.kn), walls, []),
                           safety_factor=self.safety_factor, guard_overlap_fraction=0.5)
        dt = probe.dt
        speed = self.wall_speed * SIZE / dt
        gain_speed = min(self.wall_speed, self.servo_gain * self.pressure / self.kn) * SIZE / dt
        w0 = walls[1].point[0] - walls[3].point[0]
        h0 = walls[2].point[1] - walls[0].point[1]
        p = self.pressure
        effects = [ContactFriction(self.friction, self.stiffness_ratio), LocalDamping(0.7),
                   WallServo("top", p * w0, gain_speed / (p * w0), speed),
                   WallServo("right", p * h0, gain_speed / (p * h0), speed)]
        sim = Simulation(Scene(particles, ContactLaw(self.kn), walls, effects),
                         safety_factor=self.safety_factor, parallel=parallel,
                         guard_overlap_fraction=self.guard, domain=box_domain(walls, SIZE))
        return sim, [Trigger(self.check_every, self.follow)]

    def stress_observer(self):
        """A Trigger recording the largest wall stress of the run in ``self.max_stress``."""
        self.max_stress = 0.0

        def watch(sim):
            self.max_stress = max(self.max_stress, *self.stresses(sim))

        return Trigger(20, watch)

    def overlap_bound(self, sim):
        """3 x the measured max S/A at k_n/sigma = 1e3 (2.9e-2, docs/contact-law.md),
        scaled as (sigma / k_n)^(2/3) with the largest wall stress of the run; at most
        the guard."""
        sigma = max(getattr(self, "max_stress", 0.0), self.pressure)
        return min(3.0 * 2.9e-2 * (1e3 * sigma / self.kn) ** (2.0 / 3.0), self.guard)

    def equilibrium_rows(self, name, tolerance, end_bound, end_note):
        """Rows judging the end state: stresses at the target, overlaps at sigma0."""
        def extra(sim, mon):
            sx, sy = self.stresses(sim)
            e = sim.energy()
            ratio = e["kinetic"] / max(e["elastic"], 1e-300)
            err = max(abs(sx / self.pressure - 1.0), abs(sy / self.pressure - 1.0))
            return [upper(name, "|wall stress / sigma0 - 1| at the end (worse wall)", err,
                          tolerance, f"sxx/p={sx / self.pressure:.4f}, "
                                     f"syy/p={sy / self.pressure:.4f}, "
                                     f"z={sim.coordination_number():.2f}, K/E={ratio:.2g}"),
                    upper(name, "max overlap / smaller area at the end (at sigma0)",
                          overlap_fraction(sim), end_bound, end_note)]
        return extra

    def follow(self, sim):
        """Servo targets follow the box size (the stress, not the force, is prescribed)."""
        w, h = self.extent(sim)
        sim.set_servo_target("top", self.pressure * w)
        sim.set_servo_target("right", self.pressure * h)

    @staticmethod
    def extent(sim):
        q = sim.wall_point
        return q[1, 0] - q[3, 0], q[2, 1] - q[0, 1]

    def stresses(self, sim):
        w, h = self.extent(sim)
        return sim.wall_force("right")[0] / h, sim.wall_force("top")[1] / w


OVERLAP_NOTE = "3 x 2.9e-2 (1e3 sigma_max/k_n)^(2/3), sigma_max the largest wall stress"


def _wall_work_scale(sim):
    e = sim.energy()
    return max(abs(e["wall_work"]), 1e-300)


# --------------------------------------------------------------------------- 1 vertex-vertex

def _two_pentagons(offset, v, spin, effects, gap=1e-3):
    """Pentagon 0 vertex up at the origin, pentagon 1 vertex down above it."""
    poly = pentagon(SIZE)
    rc = float(np.max(np.hypot(*poly.T)))
    shapes = ShapeTable.from_polygons([poly])
    p = Particles(shapes, [0, 0], [[0.0, 0.0], [offset * SIZE, 2.0 * rc + gap * SIZE]],
                  [0.0, np.pi], [[0.0, v], [0.0, -v]], [spin, -spin], density=DENSITY)
    return p


def vertex_vertex_impact(quick=False):
    rows = []
    variants = [("head-on", 0.0, 0.0, []), ("offset 5% + spin, mu=0.5", 0.05, 20.0,
                                            [ContactFriction(0.5)])]
    if not quick:
        variants.insert(1, ("offset 1e-6 size", 1e-6, 0.0, []))
        variants.append(("offset 20% + spin, mu=0.5, e=0.5", 0.2, -40.0,
                         [ContactFriction(0.5), ContactDamping(0.5)]))
    v = 0.5
    for label, offset, spin, effects in variants:
        name = f"vertex-vertex impact, {label}"

        def make(parallel, offset=offset, spin=spin, effects=effects):
            p = _two_pentagons(offset, v, spin, effects)
            return Simulation(Scene(p, ContactLaw(KN), [], list(effects)), parallel=parallel,
                              domain=(-1.0, -1.0, 1.0, 1.0)), []

        sim0, _ = make(False)
        k0 = sim0.energy()["kinetic"]
        s_bound = energy_overlap_bound(k0 * 1.001, _coefficient(SIZE), sim0.area[0])

        def extra(sim, mon, k0=k0, effects=effects, name=name):
            out = []
            e = sim.energy()
            separated = sim.contacts()["contact_i"].size == 0
            out.append(upper(name, "still in contact at the end (1 = yes)", 0 if separated else 1,
                             0))
            if not effects:
                err = abs(e["kinetic"] - k0) / k0
                out.append(upper(name, "|kinetic after - before| / before (e=1, mu=0)", err,
                                 1e-6))
            return out

        rows += run_case(Case(name, make, 1000, (-1.0, -1.0, 1.0, 1.0),
                              lambda s, k0=k0: k0, 1e-3, s_bound,
                              overlap_note="c S^2/2 <= initial kinetic energy",
                              energy_note="scale: initial kinetic energy",
                              det_steps=window(quick), det_start=0, extra=extra))
    return rows


def vertex_on_vertex_rest(quick=False):
    """A pentagon balanced vertex-down on the top vertex of another standing on the floor."""
    name = "vertex resting on a vertex"
    poly = pentagon(SIZE)
    rc = float(np.max(np.hypot(*poly.T)))
    r_in = _inradius(poly)
    shapes = ShapeTable.from_polygons([poly])
    y0 = r_in + 1e-4 * SIZE
    y1 = y0 + 2.0 * rc + 1e-4 * SIZE
    domain = (-0.1, -0.01, 0.1, 0.1)

    def make(parallel):
        p = Particles(shapes, [0, 0], [[0.0, y0], [0.0, y1]], [0.0, np.pi], density=DENSITY)
        floor = LineWall((0.0, 0.0), (0.0, 1.0), name="floor")
        return Simulation(Scene(p, ContactLaw(KN), [floor],
                                [Gravity(), ContactFriction(0.5), ContactDamping(0.3)]),
                          parallel=parallel, domain=domain), []

    sim0, _ = make(False)
    mass = float(sim0.mass[0])
    # everything the particles can release falling to the floor, plus nothing kinetic
    available = mass * G * (y0 - r_in) + mass * G * (y1 - r_in)
    s_bound = energy_overlap_bound(available, _coefficient(SIZE), sim0.area[0])
    # static vertex on vertex: rhombus of diagonals d and d tan(54 deg), chord d tan(54 deg)
    t = np.tan(np.radians(54.0))
    d = (2.0 * mass * G / (_coefficient(SIZE) * t * t)) ** (1.0 / 3.0)
    s_static = 0.5 * t * d * d / sim0.area[0]
    seconds = 0.1 if quick else 1.0
    steps = int(seconds / sim0.dt)

    def extra(sim, mon):
        toppled = abs(sim.pos[1, 0]) > 0.1 * SIZE
        return [Row(name, "upper pentagon toppled (information)", float(toppled), np.nan, True,
                    f"x = {sim.pos[1, 0] / SIZE:.3g} sizes after {seconds:g} s; static "
                    f"vertex-vertex overlap {s_static:.2g} of the area")]

    return run_case(Case(name, make, steps, domain, lambda s: mass * G * SIZE, 1e-3, s_bound,
                         overlap_note="all potential energy into one contact",
                         energy_note="scale: m g size", every=10,
                         det_steps=window(quick), extra=extra))


# --------------------------------------------------------------------------- 2 parallel edges

def slab_polygon(size):
    """A flat convex pentagon 6 x 1 sizes with a long flat top face."""
    return size * np.array([[-3.0, 0.0], [3.0, 0.0], [3.2, 0.5], [2.8, 1.0], [-3.0, 1.0]])


def parallel_edges(quick=False):
    rows = []
    tilts = (0.01, 1.0) if quick else (0.01, 0.1, 1.0)
    v = 0.2
    slab = slab_polygon(SIZE)
    poly = pentagon(SIZE)
    shapes = ShapeTable.from_polygons([slab, poly])
    slab_local = shapes.polygon(0)
    pent_local = shapes.polygon(1)
    ya = -slab_local[:, 1].min()
    top = ya + slab_local[:, 1].max()
    domain = (-0.2, -0.01, 0.2, 0.2)
    # the slider starts 2 sizes from the left end of the 5.8-size face and must not
    # reach the right end (falling off the slab is a different case, see docs)
    seconds = 0.05 if quick else 0.2
    variants = [(t, []) for t in tilts]
    if not quick:
        variants.append((0.1, [ContactFriction(0.3), ContactDamping(0.5)]))
    for tilt, effects in variants:
        a = np.radians(tilt)
        rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        yb = top - (pent_local @ rot.T)[:, 1].min() + 1e-6 * SIZE
        label = f"{tilt:g} deg" + (", mu=0.3, e=0.5" if effects else ", mu=0")
        name = f"nearly parallel edges sliding, {label}"

        def make(parallel, a=a, yb=yb, effects=effects):
            p = Particles(shapes, [0, 1], [[0.0, ya], [-2.0 * SIZE, yb]], [0.0, a],
                          [[0.0, 0.0], [v, 0.0]], density=DENSITY)
            floor = LineWall((0.0, 0.0), (0.0, 1.0), name="floor")
            return Simulation(Scene(p, ContactLaw(KN), [floor], [Gravity()] + list(effects)),
                              parallel=parallel, domain=domain), []

        sim0, _ = make(False)
        m1 = float(sim0.mass[1])
        k0 = 0.5 * m1 * v * v
        available = k0 + m1 * G * (yb - _inradius(poly)) + float(sim0.mass[0]) * G * 1e-6
        s_bound = energy_overlap_bound(available, _coefficient(SIZE, sim0.size[0]),
                                       sim0.area[1])
        steps = int(seconds / sim0.dt)
        tilt_seen = {"min": np.inf, "max": -np.inf}

        def watch(s, tilt_seen=tilt_seen):
            if s.contacts()["contact_i"].size:
                rel = np.degrees(s.ang[1] - s.ang[0])
                tilt_seen["min"] = min(tilt_seen["min"], abs(rel))
                tilt_seen["max"] = max(tilt_seen["max"], abs(rel))

        def extra(sim, mon, name=name, tilt_seen=tilt_seen):
            return [Row(name, "relative tilt in contact, deg (information)", tilt_seen["max"],
                        np.nan, True, f"min |tilt| {tilt_seen['min']:.3g} deg, slid "
                                      f"{(sim.pos[1, 0] + 2 * SIZE) / SIZE:.2f} sizes")]

        rows += run_case(Case(name, make, steps, domain, lambda s, k0=k0: k0, 1e-3,
                              s_bound, overlap_note="c S^2/2 <= available energy",
                              energy_note="scale: initial kinetic energy of the slider",
                              det_steps=window(quick), det_start=steps // 2, extra=extra,
                              observers=[Trigger(5, watch)]))
    return rows


# --------------------------------------------------------------------------- 3 slivers, short edges

def _gas_and_pile(label, shapes, n, quick, seed):
    rows = []
    # (a) undamped frictionless gas: every collision must conserve energy
    speed = 0.5
    particles, walls = box_of(shapes, n, spacing=1.05, seed=seed, speed=speed)
    domain = box_domain(walls, SIZE)
    name = f"{label}: undamped gas"

    def make_gas(parallel):
        particles, walls = box_of(shapes, n, spacing=1.05, seed=seed, speed=speed)
        return Simulation(Scene(particles, ContactLaw(KN), walls, []), parallel=parallel,
                          domain=domain), []

    sim0, _ = make_gas(False)
    k0 = sim0.energy()["kinetic"]
    s_bound = energy_overlap_bound(k0, KN / float(sim0.size.max()) ** 2, sim0.area.min())
    steps = 4000 if quick else 40000
    rows += run_case(Case(name, make_gas, steps, domain, lambda s: k0, 1e-3,
                          min(s_bound, 0.25), overlap_note="c S^2/2 <= total kinetic energy",
                          energy_note="scale: initial kinetic energy", every=5,
                          det_steps=window(quick), det_start=steps // 2))
    # (b) pile settling under gravity with friction and damping
    name = f"{label}: settling pile"
    particles, walls = box_of(shapes, n, spacing=1.1, seed=seed + 1)
    walls = [w for w in walls if w.name != "top"]
    domain = box_domain(walls, SIZE)
    domain = (domain[0], domain[1], domain[2], 1.0)

    def make_pile(parallel):
        particles, walls = box_of(shapes, n, spacing=1.1, seed=seed + 1)
        walls = [w for w in walls if w.name != "top"]
        return Simulation(Scene(particles, ContactLaw(KN), walls,
                                [Gravity(), ContactFriction(0.5), ContactDamping(0.3)]),
                          parallel=parallel, domain=domain), []

    sim0, _ = make_pile(False)
    steps = int((0.12 if quick else 0.8) / sim0.dt)
    eg0 = sim0.energy()["gravitational"]
    floor = walls[0].point[1]
    available = float(np.sum(sim0.mass * G * (sim0.pos[:, 1] - floor)))
    s_bound = energy_overlap_bound(available, KN / float(sim0.size.max()) ** 2, sim0.area.min())

    def released(s):
        return eg0 - s.energy()["gravitational"]

    def extra(sim, mon, name=name):
        e = sim.energy()
        return [Row(name, "kinetic / released potential energy at the end (information)",
                    e["kinetic"] / max(released(sim), 1e-300), np.nan, True,
                    f"{steps} steps, z = {sim.coordination_number():.2f}")]

    rows += run_case(Case(name, make_pile, steps, domain, released, 1e-3,
                          min(s_bound, 0.05),
                          overlap_note="min(all potential energy into one contact, 5%)",
                          energy_note="scale: potential energy released", every=5,
                          det_steps=window(quick), det_start=steps // 2, extra=extra))
    return rows


def slivers(quick=False):
    shapes = ShapeTable.from_polygons([pentagon(SIZE * (1.0 + 0.2 * s), aspect_ratio=5.0)
                                       for s in (-1.0, -0.5, 0.0, 0.5, 1.0)])
    return _gas_and_pile("sliver pentagons 5:1", shapes, 20 if quick else 120, quick, seed=11)


def short_edges(quick=False):
    rng = np.random.default_rng(7)
    shapes = ShapeTable.from_polygons([short_edge_pentagon(SIZE, 1e-3, rng) for _ in range(6)])
    return _gas_and_pile("short edge 1e-3 of size", shapes, 20 if quick else 120, quick,
                         seed=13)


# --------------------------------------------------------------------------- 4 size ratio 10:1

def size_ratio(quick=False):
    """A 2 mm pentagon pressed by a 2 cm one into the notch between two others."""
    name = "size ratio 10:1, small particle trapped"
    big, small = 2.0 * SIZE, 0.2 * SIZE
    pb_, ps_ = pentagon(big), pentagon(small)
    shapes = ShapeTable.from_polygons([pb_, ps_])
    pb_, ps_ = shapes.polygon(0), shapes.polygon(1)
    r_big = float(np.max(np.hypot(*pb_.T)))
    half_width = float(pb_[:, 0].max())
    y_side = float(pb_[np.argmax(pb_[:, 0]), 1])     # height of the side vertex
    ya = -pb_[:, 1].min()
    gap = 0.3 * small
    xa = half_width + 0.5 * gap
    # the small one sits in the notch above the side vertices; the third big
    # one comes down vertex first onto it
    ys = ya + y_side + 0.5 * small + 1e-3 * small
    ytop = ys + 0.5 * small + r_big + 0.02 * SIZE
    domain = (-0.1, -0.01, 0.1, 0.2)

    def make(parallel):
        p = Particles(shapes, [0, 0, 1, 0], [[-xa, ya], [xa, ya], [0.0, ys], [0.0, ytop]],
                      [0.0, 0.0, 0.3, np.pi], density=DENSITY)
        walls = [LineWall((0.0, 0.0), (0.0, 1.0), name="floor"),
                 LineWall((-xa - half_width, 0.0), (1.0, 0.0), name="left"),
                 LineWall((xa + half_width, 0.0), (-1.0, 0.0), name="right")]
        return Simulation(Scene(p, ContactLaw(KN), walls,
                                [Gravity(), ContactFriction(0.5), ContactDamping(0.3)]),
                          parallel=parallel, domain=domain), []

    sim0, _ = make(False)
    m_big = float(sim0.mass[0])
    # the full weight of the top particle on one vertex pressing a face of the small one
    c = _coefficient(big, small)
    t2 = np.tan(np.radians(54.0)) ** 2
    d = (m_big * G / (2.0 * c * t2)) ** (1.0 / 3.0)
    s_static = np.tan(np.radians(54.0)) * d * d / sim0.area[1]
    # The top particle can sink at most by the small one's size (plus the initial
    # gap) before it rests on the two others: the most energy one contact can take.
    drop = small + (ytop - ys - 0.5 * small - r_big)
    s_bound = energy_overlap_bound(m_big * G * drop, c, sim0.area[1])
    seconds = 0.05 if quick else 0.5
    steps = int(seconds / sim0.dt)

    def extra(sim, mon):
        trapped = (abs(sim.pos[2, 0]) < xa) and (sim.pos[2, 1] < sim.pos[3, 1])
        cc = sim.contacts()
        on_small = (cc["contact_i"] == 2) | (cc["contact_j"] == 2)
        s_end = float(cc["contact_overlap"][on_small].max()) / sim0.area[1] if on_small.any() \
            else 0.0
        return [upper(name, "small particle still between the large ones (1 = no)",
                      0 if trapped else 1, 0, f"small at ({sim.pos[2, 0] / small:.2f}, "
                      f"{sim.pos[2, 1] / small:.2f}) small sizes; {steps} steps, dt = "
                      f"{sim.dt:.3g} s"),
                Row(name, "overlap on the small one at the end / area (information)", s_end,
                    np.nan, True, f"static estimate, full top weight on one vertex: "
                                  f"{s_static:.3g}; K = {sim.energy()['kinetic']:.2g} J/m")]

    return run_case(Case(name, make, steps, domain, lambda s: m_big * G * SIZE, 1e-3,
                         s_bound, overlap_note="c S^2/2 <= m_big g (small size + gap)",
                         energy_note="scale: m_big g size", every=5,
                         det_steps=window(quick), extra=extra))


# --------------------------------------------------------------------------- 5 time step, stiffness

def time_step_09(quick=False):
    """Dense undamped gases and a frictional servo packing at dt = 0.9 x the critical step.

    The critical step is that of the current contacts (``critical_time_step``),
    which shortens as the gas clusters or the packing is compressed; dt follows it
    (``FollowCritical``), since a fixed dt would be stopped by the time-step check.
    """
    rows = []
    n = 64 if quick else 300
    variants = [("mu=0", [])] + ([] if quick else [("mu=0.5", [ContactFriction(0.5)])])
    for label, effects in variants:
        name = f"dt = 0.9 critical, undamped packing, {label}"
        particles, walls = lattice_box(n, SIZE, spacing=0.97, size_spread=0.2, seed=5,
                                       speed=0.3)
        domain = box_domain(walls, SIZE)

        def make(parallel, effects=effects):
            particles, walls = lattice_box(n, SIZE, spacing=0.97, size_spread=0.2, seed=5,
                                           speed=0.3)
            return (Simulation(Scene(particles, ContactLaw(KN), walls, list(effects)),
                               safety_factor=0.9, parallel=parallel, domain=domain),
                    [FollowCritical(0.9).trigger()])

        sim0, _ = make(False)
        e0 = sim0.energy()
        total = e0["kinetic"] + e0["elastic"]
        s_bound = energy_overlap_bound(total, KN / float(sim0.size.max()) ** 2,
                                       sim0.area.min())
        steps = 5000 if quick else 50000

        def extra(sim, mon, name=name, total=total):
            e = sim.energy()
            return [upper(name, "|balance error| / initial energy at the end",
                          abs(e["balance_error"]) / total, 1e-2,
                          f"z = {sim.coordination_number():.2f}")]

        rows += run_case(Case(name, make, steps, domain, lambda s, t=total: t, 5e-2,
                              min(s_bound, 0.25),
                              overlap_note="c S^2/2 <= initial energy",
                              energy_note="scale: initial kinetic + elastic", every=5,
                              det_steps=window(quick), det_start=steps // 2, extra=extra))
    # a frictional packing under load, where every particle has several sticking contacts,
    # and (full mode) a frictionless one at k_n/sigma0 = 10, where vertex overlaps are deep
    # and vertex contacts stiffen with their chord
    variants = [(0.9, 1e4, 0.3)] + ([] if quick else [(0.5, 1e4, 0.3), (0.9, 10.0, 0.0)])
    for sf, ratio, mu in variants:
        # at k_n/sigma0 = 10 equilibrium needs overlaps near the default guard's 25 %
        packing = ServoPacking(36 if quick else 144, KN / ratio, KN, friction=mu,
                               safety_factor=sf, check_every=200,
                               guard=0.4 if ratio <= 10.0 else 0.25)
        name = f"dt = {sf:g} critical, servo packing k_n/sigma0 = {ratio:g}, mu={mu:g}"

        def make(parallel, packing=packing, sf=sf):
            sim, triggers = packing.make(parallel)
            return sim, triggers + [FollowCritical(sf).trigger()]

        steps = 8000 if quick else 40000
        _, walls = packing.scene()

        chatter = Chatter()

        def extra(sim, mon, name=name, chatter=chatter):
            e = sim.energy()
            return [upper(name, "tangential springs reversing sign per contact-step",
                          chatter.fraction, 0.05,
                          f"{chatter.samples} contact-steps; friction loss / wall work "
                          f"{e['friction_loss'] / e['wall_work']:.3g}, local damping loss / "
                          f"wall work {e['local_damping_loss'] / e['wall_work']:.3g}")]

        rows += run_case(Case(name, make, steps, box_domain(walls, SIZE),
                              _wall_work_scale, 1e-2, packing.overlap_bound,
                              overlap_note=OVERLAP_NOTE,
                              energy_note="scale: work done by the walls", every=20,
                              det_steps=window(quick), on_resume=packing.follow,
                              det_align=packing.check_every, extra=extra,
                              observers=[packing.stress_observer(), Trigger(1, chatter)]))
    return rows


def stiffness_ratio(quick=False):
    """Servo compression to sigma0 with k_n / sigma0 = 10 ... 1e6 (default time step).

    At k_n / sigma0 = 10 equilibrium needs overlaps beyond the guard's 25 % of
    the area (vertex overlaps scale as (sigma0 / k_n)^(2/3)): a clean stop by the
    guard is the expected outcome there, and what is checked before it.
    """
    rows = []
    n = 36 if quick else 144
    kn = 1e8
    ratios = (10.0, 1e3, 1e6) if quick else (10.0, 1e2, 1e3, 1e4, 1e5, 1e6)
    for ratio in ratios:
        packing = ServoPacking(n, kn / ratio, kn, check_every=200)
        name = f"k_n/sigma0 = {ratio:g}, servo compression"
        steps = 15000 if quick else 60000
        steps -= steps % packing.check_every
        _, walls = packing.scene()
        guard_ok = ratio <= 10.0

        def extra(sim, mon, name=name, packing=packing):
            sx, sy = packing.stresses(sim)
            end = overlap_fraction(sim)
            return [Row(name, "wall stresses / sigma0 at the end (information)",
                        0.5 * (sx + sy) / packing.pressure, np.nan, True,
                        f"sxx/p={sx / packing.pressure:.3f}, syy/p={sy / packing.pressure:.3f}, "
                        f"z={sim.coordination_number():.2f}, step {sim.step}, largest wall "
                        f"stress {packing.max_stress / packing.pressure:.3g} sigma0"),
                    Row(name, "max overlap / area at the end (information)", end, np.nan,
                        True, f"scaling 2.9e-2 (1e3 sigma0/k_n)^(2/3) = "
                              f"{2.9e-2 * (1e3 * packing.pressure / packing.kn) ** (2 / 3):.3g}")]

        case = Case(name, packing.make, steps, box_domain(walls, SIZE), _wall_work_scale, 1e-2,
                    packing.overlap_bound, overlap_note=OVERLAP_NOTE,
                    energy_note="scale: work done by the walls", every=20,
                    det_steps=window(quick), extra=extra, allow_guard_stop=guard_ok,
                    on_resume=packing.follow, det_align=packing.check_every,
                    observers=[packing.stress_observer()])
        r = run_case(case)
        if guard_ok:
            err = case.results["error"]
            msg = str(err) if err is not None else ""
            clear = bool(re.match(r"step \d+: .*particles? \d+", msg))
            r.append(upper(name, "outcome: completed, or stopped by the guard with a clear "
                                 "message (0 = yes)", 0 if (err is None or clear) else 1, 0,
                           msg[:150] or "completed"))
        rows += r
    return rows


# --------------------------------------------------------------------------- 6 high-speed impact

def high_speed_impact(quick=False):
    """Approach speed such that the overlap after one step is 20 % of the area.

    Each pentagon then moves 0.12 (face-face) or 0.17 (vertex-face) of its size
    per step, above the default ``guard_step_fraction`` 0.1, so the step guard
    stops the run before the contact, whatever the overlap guard: at that speed
    the overlap guard alone (raised to 0.9) lets the pentagons pass through each
    other (their kinetic energy exceeds the largest the contact can store).
    """
    rows = []
    poly = pentagon(SIZE)
    shapes = ShapeTable.from_polygons([poly])
    poly = shapes.polygon(0)
    area = float(shapes.area[0])
    edge = float(shapes.max_edge[0])
    r_in = _inradius(poly)
    rc = float(np.max(np.hypot(*poly.T)))
    gap = 1e-6 * SIZE
    probe = Simulation(Scene(Particles(shapes, [0], [[0.0, 0.0]], density=DENSITY),
                             ContactLaw(KN)))
    dt = probe.dt
    t54 = np.tan(np.radians(54.0))
    variants = [
        # face on face: S = l d (pentagon 0 turned face up, pentagon 1 face down)
        ("face-face", 2.0 * r_in + gap, (np.pi, 0.0), 0.2 * area / edge),
        # vertex into face: S = tan(54) d^2
        ("vertex-face", r_in + rc + gap, (0.0, 0.0), np.sqrt(0.2 * area / t54)),
    ]
    guards = (0.25,) if quick else (0.25, 0.5, 0.9)
    for label, dist, angles, depth in variants:
        v_rel = (depth + gap) / dt
        for guard in guards:
            name = f"high-speed impact {label}, v = {v_rel:.3g} m/s, guard {guard:g}"

            def make(parallel, dist=dist, angles=angles, v_rel=v_rel, guard=guard):
                p = Particles(shapes, [0, 0], [[0.0, 0.0], [0.0, dist]], list(angles),
                              [[0.0, 0.5 * v_rel], [0.0, -0.5 * v_rel]], density=DENSITY)
                return Simulation(Scene(p, ContactLaw(KN)), parallel=parallel,
                                  guard_overlap_fraction=guard,
                                  domain=(-1.0, -1.0, 1.0, 1.0)), []

            sim0, _ = make(False)
            k0 = sim0.energy()["kinetic"]
            s_bound = energy_overlap_bound(k0 * 1.001, _coefficient(SIZE), area)

            case = Case(name, make, 400, (-1.0, -1.0, 1.0, 1.0), lambda s, k0=k0: k0, 1e-3,
                        max(min(s_bound, guard), 0.0),
                        overlap_note="the guard's limit (or c S^2/2 <= kinetic energy)",
                        energy_note="scale: initial kinetic energy", allow_guard_stop=True,
                        det_steps=400, det_start=0)
            r = run_case(case)
            err = case.results["error"]
            sim = case.results["sim"]
            if err is None:
                e = sim.energy()
                r.append(upper(name, "outcome: resolved, |kinetic after - before| / before",
                               abs(e["kinetic"] - k0) / k0, 1e-3,
                               f"max overlap {case.results['monitor'].max_overlap:.3g}"))
            else:
                msg = str(err)
                clear = bool(re.match(r"step \d+: .*particles? \d+", msg))
                r.append(upper(name, "outcome: stopped by the guard, message names step and "
                                     "particles (0 = yes)", 0 if clear else 1, 0, msg[:150]))
            # the guard may stop the run only by its limit: the overlap row above
            # then compares the worst overlap seen (before the stop) with the limit
            rows += r
    return rows


# --------------------------------------------------------------------------- 7 confinement 10 MPa

def confinement_10mpa(quick=False):
    n = 49 if quick else 400
    pressure = 1e7
    kn = 1e4 * pressure       # k_n / sigma0 = 1e4, the documented working range
    packing = ServoPacking(n, pressure, kn, check_every=200)
    name = f"dense packing of {n} under 10 MPa (servo walls, k_n = {kn:g} Pa)"
    steps = 16000 if quick else 60000
    _, walls = packing.scene()
    return run_case(Case(name, packing.make, steps, box_domain(walls, SIZE), _wall_work_scale,
                         1e-2, packing.overlap_bound, overlap_note=OVERLAP_NOTE,
                         energy_note="scale: work done by the walls", every=20,
                         det_steps=window(quick), on_resume=packing.follow,
                         det_align=packing.check_every,
                         observers=[packing.stress_observer()],
                         extra=packing.equilibrium_rows(
                             name, 0.02, 1e-2, "2 x the 4.7e-3 max of docs/contact-law.md at "
                                               "k_n/sigma0 = 1e4")))


# --------------------------------------------------------------------------- 8 corner wedge

def corner_wedge(quick=False):
    """Pentagons pressed by a servo platen into the corners between the platen and the walls.

    The platen (a SegmentWall, a box with corners) leaves a gap of 0.4 sizes to
    each side wall: particles wedge between the platen's corner and the wall.
    """
    name = "wedged between a side wall and a platen corner"
    gap = 0.4 * SIZE
    sigma = KN / 1e3
    particles, _ = lattice_box(18, SIZE, spacing=1.05, width=5, size_spread=0.2, seed=21)
    pos = particles.positions
    rmax = float(particles.shapes.circumradius.max())
    width = float(np.ptp(pos[:, 0])) + 2.0 * rmax + 0.1 * SIZE
    x_shift = 0.5 * width - 0.5 * (pos[:, 0].min() + pos[:, 0].max())
    y_shift = 0.7 * SIZE - pos[:, 1].min()
    y_platen = pos[:, 1].max() + y_shift + 0.7 * SIZE
    domain = (-SIZE, -SIZE, width + SIZE, y_platen + 2 * SIZE)
    force = sigma * (width - 2.0 * gap)

    def make(parallel):
        particles, _ = lattice_box(18, SIZE, spacing=1.05, width=5, size_spread=0.2, seed=21)
        p = Particles(particles.shapes, particles.shape_index,
                      particles.positions + [x_shift, y_shift], particles.angles,
                      density=DENSITY)
        walls = [LineWall((0.0, 0.0), (0.0, 1.0), name="floor"),
                 LineWall((0.0, 0.0), (1.0, 0.0), name="left"),
                 LineWall((width, 0.0), (-1.0, 0.0), name="right"),
                 SegmentWall((width - gap, y_platen), (gap, y_platen), thickness=SIZE,
                             name="platen")]
        effects = [Gravity(), ContactFriction(0.3), ContactDamping(0.3)]
        probe = Simulation(Scene(p, ContactLaw(KN), walls, effects))     # the run's dt
        speed = 2e-4 * SIZE / probe.dt
        return Simulation(Scene(p, ContactLaw(KN), walls,
                                effects + [WallServo("platen", force, speed / force, speed)]),
                          parallel=parallel, domain=domain), []

    steps = 15000 if quick else 60000
    bound = 3.0 * 2.9e-2     # k_n/sigma = 1e3: 3 x the documented max S/A

    def extra(sim, mon):
        f = sim.wall_force("platen")[1]        # the particles push the platen up
        return [upper(name, "|platen force / target - 1|", abs(f / force - 1.0), 0.05,
                      f"platen moved {-sim.wall_displacement[3, 1] / SIZE:.2f} sizes, "
                      f"z = {sim.coordination_number():.2f}")]

    return run_case(Case(name, make, steps, domain, _wall_work_scale, 1e-2, bound,
                         overlap_note="3 x the documented max S/A at k_n/sigma = 1e3",
                         energy_note="scale: work done by the platen", every=20,
                         det_steps=window(quick), extra=extra))


# --------------------------------------------------------------------------- 9 long undamped run

# Energy random walk of the undamped packing at the default step, per sqrt(step),
# in units of E0: 3.4e-6, measured over 1e6 steps (dt^2.6 at a fixed number of
# steps; vertex crossings of an edge line, where U'' jumps, give 86 % of it).
WALK_RATE = 3.4e-6
WALK_OFFSET = 4e-4       # the O(dt^2) offset of E from the leapfrog's shadow energy


def long_undamped(quick=False):
    """A servo-compressed frictionless packing, stirred, then run undamped with fixed walls.

    U = c S^2 / 2 is C^1 only (its second derivative jumps when a vertex crosses
    an edge line), so the leapfrog's shadow energy is not conserved exactly:
    E random-walks (no secular drift). The rows state that law: the walk rate,
    the drift's t statistic over blocks, and |E - E0| within three standard
    deviations of the walk, 3 WALK_RATE sqrt(steps) + WALK_OFFSET.
    """
    n = 64
    steps = 20_000 if quick else 1_000_000
    name = f"undamped packing of {n}, {steps:.0e} steps"
    packing = ServoPacking(n, KN / 1e4, KN, friction=0.0, check_every=200)
    prep, trig = packing.make(False)
    prep.run(10000, triggers=trig, progress=False)
    shapes = prep.scene.particles.shapes
    rng = np.random.default_rng(3)
    elastic = prep.energy()["elastic"]
    mass = prep.mass
    vel = rng.normal(0.0, 1.0, (n, 2))
    vel -= np.average(vel, axis=0, weights=mass)
    vel *= np.sqrt(elastic / (0.5 * np.sum(mass * np.sum(vel ** 2, axis=1))))  # K0 = E0
    walls = [LineWall(prep.wall_point[k], prep.wall_normal[k], name=nm)
             for k, nm in enumerate(["bottom", "right", "top", "left"])]
    pos, ang, index = prep.pos.copy(), prep.ang.copy(), prep.shape.copy()
    domain = box_domain(walls, SIZE)

    def make(parallel):
        p = Particles(shapes, index, pos, ang, vel, density=DENSITY)
        return Simulation(Scene(p, ContactLaw(KN), walls, []), parallel=parallel,
                          domain=domain), []

    sim0, _ = make(False)
    e0 = sim0.energy()
    total = e0["kinetic"] + e0["elastic"]
    every = 100 if quick else 1000
    bound = 3.0 * WALK_RATE * np.sqrt(steps) + WALK_OFFSET
    series = []

    def record(s):
        e = s.energy()
        series.append((s.step, (e["kinetic"] + e["elastic"] - total) / total))

    def extra(sim, mon):
        a = np.array(series)
        worst = float(np.max(np.abs(a[:, 1])))
        slope = float(np.polyfit(a[:, 0], a[:, 1], 1)[0])
        lag = 10
        rate = float(np.sqrt(np.mean((a[lag:, 1] - a[:-lag, 1]) ** 2) / (lag * every)))
        blocks = np.diff(a[::lag, 1])
        t = float(np.mean(blocks) / (np.std(blocks, ddof=1) / np.sqrt(blocks.size)))
        return [upper(name, "max |E - E0| / E0 (kinetic + elastic)", worst, bound,
                      f"z = {sim.coordination_number():.2f}, {sim.n_rebuilds} rebuilds; "
                      f"bound 3 x {WALK_RATE:g} sqrt(steps) + {WALK_OFFSET:g}"),
                upper(name, "|drift over the run| / E0 (linear fit x steps)",
                      abs(slope) * steps, bound,
                      f"slope {slope * 1e6:+.3g} per 1e6 steps"),
                upper(name, "energy random-walk rate per sqrt(step) / E0", rate,
                      2.0 * WALK_RATE, f"over lags of {lag * every} steps"),
                upper(name, "|t| of the mean energy change over blocks (secular drift)",
                      abs(t), 4.0, f"{blocks.size} blocks of {lag * every} steps")]

    return run_case(Case(name, make, steps, domain, lambda s: total, bound,
                         energy_overlap_bound(total, KN / float(sim0.size.max()) ** 2,
                                              sim0.area.min()),
                         overlap_note="c S^2/2 <= total energy", every=every,
                         energy_note="scale: initial kinetic + elastic; bound: the random walk",
                         det_steps=window(quick), extra=extra,
                         observers=[Trigger(every, record)]))


# --------------------------------------------------------------------------- guard demonstration

def guard_demo(quick=False):
    """A run made unstable on purpose stops with a clear error; its checkpoint resumes.

    A servo packing (k_n / sigma0 = 1e4) is brought to rest at the default step,
    then the time step is set to 3 x critical with ``set_time_step(dt,
    validate=False)`` and the run continues with a checkpoint every 5 steps.
    """
    import json

    name = "instability guard, dt = 3 x critical"
    rows = []
    factor, every = 3.0, 5
    packing = ServoPacking(49, KN / 1e4, KN, check_every=200)
    sim, trig = packing.make(False)
    sim.run(4000 if quick else 10000, triggers=trig, progress=False)
    crit = sim.critical_dt
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "run.npz")
        sim.set_time_step(factor * crit, validate=False)
        step0 = sim.step
        err = None
        try:
            sim.run(20000, triggers=trig, checkpoint=path, checkpoint_every=every,
                    progress=False)
        except InstabilityError as e:
            err = e
        msg = str(err) if err is not None else ""
        m = re.match(r"step (\d+): .*particles? \d+", msg)
        rows.append(upper(name, "stopped with InstabilityError naming step and particles "
                                "(0 = yes)", 0 if m else 1, 0, msg[:160] or "no error"))
        rows.append(upper(name, "non-finite state entries at the stop", nonfinite(sim), 0))
        if err is None:
            return rows
        stop = int(m.group(1))
        rows.append(Row(name, "steps run at 3 x critical before the stop (information)",
                        stop - step0, np.nan, True, f"checkpoint every {every} steps"))
        last = (stop - 1) // every * every
        intact = False
        note = "no checkpoint was written"
        if os.path.exists(path):
            try:
                with np.load(path, allow_pickle=False) as z:
                    arrays = {k: z[k] for k in z.files}
                meta = json.loads(str(arrays["meta"]))
                finite = all(np.all(np.isfinite(arrays[k])) for k in ("pos", "ang", "vel", "spin"))
                intact = finite and meta["step"] == last
                note = (f"checkpoint at step {meta['step']} (expected {last}), finite={finite}, "
                        f"stored dt = {meta['dt'] / crit:.3g} critical")
            except Exception as e:      # a corrupt file is the failure reported
                note = f"{type(e).__name__}: {e}"
        rows.append(upper(name, "last checkpoint intact: loads, finite, at the last "
                                "checkpoint step (0 = yes)", 0 if intact else 1, 0, note))
        resumed = None
        try:
            resumed = Simulation.from_checkpoint(path, dt=0.2 * crit)
            res_err = ""
        except Exception as e:
            res_err = f"{type(e).__name__}: {e}"
        rows.append(upper(name, "Simulation.from_checkpoint(path, dt=0.2 critical) works "
                                "(0 = yes)", 0 if resumed is not None else 1, 0,
                          res_err[:160] or f"resumed at step {resumed.step}"))
        if resumed is not None:
            packing.follow(resumed)
            mon = Monitor()
            ok, res_err = True, ""
            try:
                resumed.run(3000, triggers=[Trigger(20, mon)] + trig, progress=False)
            except InstabilityError as e:
                ok, res_err = False, str(e)
            rows.append(upper(name, "resumed run of 3000 steps at 0.2 critical: errors",
                              0 if ok else 1, 0, res_err[:160]))
            rows.append(upper(name, "resumed run: non-finite state entries", nonfinite(resumed),
                              0))
    return rows


CASES = [vertex_vertex_impact, vertex_on_vertex_rest, parallel_edges, slivers, short_edges,
         size_ratio, time_step_09, stiffness_ratio, high_speed_impact, confinement_10mpa,
         corner_wedge, long_undamped, guard_demo]


def run_all(quick=False, only=None, stream=sys.stdout):
    rows = []
    header = f"{'case':<62} {'measure':<58} {'value':>10} {'bound':>9} pass"
    print(header, file=stream)
    print("-" * len(header), file=stream)
    t_all = time.perf_counter()
    for case in CASES:
        if only and not any(o in case.__name__ for o in only):
            continue
        t0 = time.perf_counter()
        for r in case(quick=quick):
            rows.append(r)
            bound = "" if not np.isfinite(r.bound) else f"{r.bound:.3g}"
            print(f"{r.case:<62.62} {r.measure:<58.58} {r.value:>10.3g} {bound:>9} "
                  f"{'yes' if r.passed else 'NO'}" + (f"  [{r.note}]" if r.note else ""),
                  file=stream, flush=True)
        print(f"  ({case.__name__}: {time.perf_counter() - t0:.1f} s)", file=stream, flush=True)
    print(f"wall time {time.perf_counter() - t_all:.1f} s", file=stream)
    return rows


def write_markdown(rows, path, seconds, quick):
    """The table of ``rows`` as markdown (for docs/stability.md)."""
    def fmt(x):
        return "" if not np.isfinite(x) else f"{x:.3g}"

    lines = [f"{'Quick' if quick else 'Full'} run: {len(rows)} rows, "
             f"{sum(not r.passed for r in rows)} failed, wall time {seconds:.0f} s, "
             f"numba threads {numba.config.NUMBA_NUM_THREADS}, load average "
             f"{os.getloadavg()[0]:.1f} at the end.", "",
             "| case | measure | value | bound | pass | note |", "|---|---|---|---|---|---|"]
    def esc(text):
        return text.replace("|", "\\|")

    for r in rows:
        lines.append(f"| {esc(r.case)} | {esc(r.measure)} | {fmt(r.value)} | {fmt(r.bound)} | "
                     f"{'yes' if r.passed else '**NO**'} | {esc(r.note)} |")
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reduced sizes, as in the test suite")
    ap.add_argument("--case", action="append", help="run only cases whose name contains this")
    ap.add_argument("--markdown", help="also write the table as markdown to this file")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = run_all(quick=args.quick, only=args.case)
    if args.markdown:
        write_markdown(rows, args.markdown, time.perf_counter() - t0, args.quick)
    failed = [r for r in rows if not r.passed]
    print(f"\n{len(rows) - len(failed)} passed, {len(failed)} failed")
    for r in failed:
        print(f"FAILED: {r.case}: {r.measure} = {r.value:.4g} (bound {r.bound:.4g}) {r.note}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
