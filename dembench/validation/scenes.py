"""Building blocks of the stability cases: odd shapes, boxes, bounds, and servo-compressed packings."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine import (ContactDamping, ContactFriction, ContactLaw, LineWall, LocalDamping,
                      Particles, Scene, Simulation, Trigger, WallServo)
from ..geometry import ShapeTable, pentagon, signed_area
from ..packing import lattice_box, shapes_in_box
from .observers import overlap_fraction
from .harness import upper
from .standard import DENSITY, KN, SIZE, circumradius


# --------------------------------------------------------------------------- bounds

def coefficient(size_a, size_b=None) -> float:
    """c = k_n / L^2 of the potential U = c S^2 / 2 (L the mean equivalent diameter), Pa/m^2."""
    l_ = size_a if size_b is None else 0.5 * (size_a + size_b)
    return KN / (l_ * l_)


def energy_overlap_bound(energy, c, area) -> float:
    """Largest overlap / ``area`` a contact can reach with ``energy`` available: c S^2 / 2 <= E."""
    return float(np.sqrt(2.0 * energy / c) / area)


OVERLAP_NOTE = "3 x 2.9e-2 (1e3 sigma_max/k_n)^(2/3), sigma_max the largest wall stress"


def wall_work_scale(sim) -> float:
    """|work done by the walls|, J/m: the energy scale of the servo cases."""
    return max(abs(sim.energy()["wall_work"]), 1e-300)


# --------------------------------------------------------------------------- shapes

def short_edge_pentagon(size, short=1e-3, rng=None) -> np.ndarray:
    """An irregular convex pentagon (5, 2) with one edge of ``short`` times ``size``.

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
        scale = size / np.sqrt(4.0 * abs(signed_area(v)) / np.pi)
    return scale * v


def slab_polygon(size) -> np.ndarray:
    """A flat convex pentagon 6 x 1 sizes with a long flat top face, (5, 2) m."""
    return size * np.array([[-3.0, 0.0], [3.0, 0.0], [3.2, 0.5], [2.8, 1.0], [-3.0, 1.0]])


def two_pentagons(offset, v, spin, gap=1e-3) -> Particles:
    """Pentagon 0 vertex up at the origin, pentagon 1 vertex down above it, approaching.

    ``offset`` (sizes) shifts the upper one sideways, ``gap`` (sizes) separates the
    vertices; the two move at -+``v`` (m/s) along y and spin at +-``spin`` (rad/s).
    """
    poly = pentagon(SIZE)
    rc = circumradius(poly)
    shapes = ShapeTable.from_polygons([poly])
    return Particles(shapes, [0, 0], [[0.0, 0.0], [offset * SIZE, 2.0 * rc + gap * SIZE]],
                     [0.0, np.pi], [[0.0, v], [0.0, -v]], [spin, -spin], density=DENSITY)


# --------------------------------------------------------------------------- boxes

def box_of(shapes, n, spacing=1.05, width=None, seed=0, speed=0.0, gap=0.05):
    """Particles of a shape table on a triangular lattice in a box of four line walls."""
    return shapes_in_box(shapes, n, np.random.default_rng(seed), spacing=spacing, width=width,
                         density=DENSITY, wall_gap=gap, speed=speed)


def box_domain(walls, margin) -> tuple:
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
    the ``precompress`` option of ``dembench.packing.compressed_box``).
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
        pos, ang = sim.state.positions.copy(), sim.state.angles.copy()
        points, z = trial_points, z_trial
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
    restitution: float | None = None   # contact damping (None: none), as in the experiments
    local_damping: float = 0.7
    _start: tuple = None
    max_stress: float = 0.0        # the largest wall stress seen by ``stress_observer``, Pa

    def scene(self):
        """(particles, walls) after the pre-compression (computed once)."""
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
        effects = [ContactFriction(self.friction, self.stiffness_ratio)]
        if self.restitution is not None:
            effects.append(ContactDamping(self.restitution))
        if self.local_damping > 0.0:
            effects.append(LocalDamping(self.local_damping))
        effects += [WallServo("top", p * w0, gain_speed / (p * w0), speed),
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
        sigma = max(self.max_stress, self.pressure)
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
        """(width, height) of the box, m."""
        q = sim.walls.point
        return q[1, 0] - q[3, 0], q[2, 1] - q[0, 1]

    def stresses(self, sim):
        """(sigma_xx, sigma_yy) on the right and top walls, Pa."""
        w, h = self.extent(sim)
        return sim.wall_force("right")[0] / h, sim.wall_force("top")[1] / w
