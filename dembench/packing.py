"""Simple regular arrangements of pentagons, for verification cases and benchmarks.

Specimens for experiments (pluviation with a bedding angle, consolidation,
trimming) are made elsewhere; these arrangements only need to be reproducible.
"""

from __future__ import annotations

import numpy as np

from .checks import check_range
from .engine.scene import LineWall, Particles
from .geometry import ShapeTable, pentagon_shape_table


def lattice_box(n_particles: int, size: float = 1e-2, spacing: float = 1.0, width: int | None = None,
                size_spread: float = 0.0, n_shapes: int = 16, aspect_ratio: float = 1.0,
                seed: int = 0, density: float = 2650.0, wall_gap: float = 0.05,
                speed: float = 0.0):
    """Pentagons on a triangular lattice in a box of four line walls.

    Parameters
    ----------
    n_particles : number of particles
    size : mean equivalent diameter, m
    spacing : lattice spacing in units of the circumdiameter of the largest shape
        (below 1 gives initial overlaps between neighbours)
    width : particles per row (default: a square-ish box)
    size_spread, n_shapes, aspect_ratio : polydispersity and shape
    seed : random orientations, shape assignment and velocities
    wall_gap : gap between the outermost lattice sites and the walls, in spacings
    speed : rms initial speed, m/s (random directions, zero total momentum)

    Returns
    -------
    particles : Particles
    walls : list of LineWall named bottom, right, top, left
    """
    rng = np.random.default_rng(seed)
    shapes = pentagon_shape_table(n_shapes, size, aspect_ratio=aspect_ratio, rng=rng,
                                  irregularity=0.0, size_spread=size_spread)
    return shapes_in_box(shapes, n_particles, rng, spacing=spacing, width=width,
                         density=density, wall_gap=wall_gap, speed=speed)


def shapes_in_box(shapes: ShapeTable, n_particles: int, rng: np.random.Generator,
                  spacing: float = 1.0, width: int | None = None, density: float = 2650.0,
                  wall_gap: float = 0.05, speed: float = 0.0):
    """Particles of any shape table on a triangular lattice in a box of four line walls.

    ``rng`` draws the shape of each site, then the orientations, then the
    velocities; the other parameters are those of ``lattice_box``. Returns
    (particles, walls).
    """
    if n_particles < 1:
        raise ValueError(f"n_particles = {n_particles}: must be >= 1")
    a = spacing * 2.0 * float(shapes.circumradius.max())
    if width is None:
        width = max(1, int(np.ceil(np.sqrt(n_particles))))
    rows = int(np.ceil(n_particles / width))
    k = np.arange(n_particles)
    r, c = k // width, k % width
    x = (c + 0.5 * (r % 2)) * a
    y = r * a * np.sqrt(3.0) / 2.0
    pos = np.column_stack([x, y])
    shape_index = rng.integers(0, shapes.n_shapes, n_particles)
    angles = rng.uniform(0.0, 2.0 * np.pi, n_particles)
    vel = np.zeros((n_particles, 2))
    if speed > 0.0:
        vel = rng.normal(0.0, speed / np.sqrt(2.0), (n_particles, 2))
        vel -= vel.mean(axis=0)
    particles = Particles(shapes, shape_index, pos, angles, vel, density=density)
    rmax = float(shapes.circumradius.max())
    gap = wall_gap * a + rmax
    xmin, xmax = -gap, (width - 0.5) * a + gap
    ymin, ymax = -gap, (rows - 1) * a * np.sqrt(3.0) / 2.0 + gap
    walls = [LineWall((0.0, ymin), (0.0, 1.0), name="bottom"),
             LineWall((xmax, 0.0), (-1.0, 0.0), name="right"),
             LineWall((0.0, ymax), (0.0, -1.0), name="top"),
             LineWall((xmin, 0.0), (1.0, 0.0), name="left")]
    return particles, walls


def compressed_box(n_particles: int, size: float = 1e-2, pressure: float = 1e5,
                   normal_stiffness: float = 1e8, friction: float = 0.3, size_spread: float = 0.2,
                   seed: int = 0, tolerance: float = 0.02, max_steps: int = 200_000,
                   progress: bool | None = None, *, wall_speed: float = 2e-4,
                   servo_speed: float | None = None, kinetic_tolerance: float = 1e-6,
                   check_every: int = 500, precompress: float = 0.0,
                   precompress_z: float = 2.5, precompress_steps: int = 300,
                   checkpoint=None, log=None):
    """A dense packing: a loose lattice compressed by servo walls to ``pressure`` (Pa).

    The top and right walls are servo-controlled, bottom and left fixed; local
    damping removes kinetic energy; friction ``friction`` during compression
    controls the density (lower is denser). Every ``check_every`` steps the
    servo targets follow the box size; the run stops when both wall stresses are
    within ``tolerance`` of the target and the kinetic energy is below
    ``kinetic_tolerance`` times the elastic energy, or after ``max_steps``.

    Keyword-only options (the defaults reproduce the original behaviour):

    wall_speed : largest wall speed, in particle sizes per time step (2e-4).
        The number of steps to compress scales with box size / wall_speed, so
        for large boxes a speed proportional to sqrt(n_particles) (a constant
        strain rate) keeps the generation time independent of N.
    servo_speed : wall speed, same units, at a force error of 100 % (the servo
        gain); default ``wall_speed``. A lower value makes the walls approach the
        target more gently than they travel.
    kinetic_tolerance : stop criterion on kinetic / elastic energy (1e-6); a
        benchmark or a starting state can use a looser one.
    check_every : steps between checks of the stop criterion (500).
    precompress : linear strain of each stage of an affine pre-compression (0:
        none). Before the servo phase, particle positions and all four walls are
        scaled towards the box centre by (1 - precompress) and relaxed for
        ``precompress_steps`` steps with fixed walls, stage after stage, until the
        coordination number exceeds ``precompress_z`` or a wall stress exceeds
        a quarter of ``pressure``. This skips the slow travel of the walls
        through the loose lattice, where colliding particles hold the servo
        walls back (e.g. 0.02 brings 18000 pentagons near jamming in ~12 stages).
    checkpoint : path; the final simulation (with its tangential contact history,
        servo walls and damping) is saved there with ``Simulation.save_checkpoint``.
    log : callable(str) or None, called at every check with the progress.

    Returns
    -------
    particles : Particles at rest (velocities zeroed), walls : list of LineWall,
    info : dict with steps, coordination number, the final wall stresses, the
    kinetic / elastic energy ratio and whether the stop criterion was met
    """
    from .engine import (ContactFriction, ContactLaw, LocalDamping, Scene, Simulation,
                         WallServo)

    check_range("wall_speed", wall_speed, 0.0, low_open=True)
    if servo_speed is None:
        servo_speed = wall_speed
    check_range("servo_speed", servo_speed, 0.0, low_open=True)
    check_every = check_range("check_every", check_every, 1, integer=True)
    check_range("precompress", precompress, 0.0, 0.5, high_open=True)
    particles, walls = lattice_box(n_particles, size, spacing=1.02, size_spread=size_spread,
                                   seed=seed)
    law = ContactLaw(normal_stiffness)
    precompress_stages = 0
    if precompress > 0.0:
        pos, ang = particles.positions.copy(), particles.angles.copy()
        wall_points = np.array([w.point for w in walls])
        while True:
            centre = 0.5 * np.array([wall_points[3, 0] + wall_points[1, 0],
                                     wall_points[0, 1] + wall_points[2, 1]])
            pos = centre + (1.0 - precompress) * (pos - centre)
            wall_points = centre + (1.0 - precompress) * (wall_points - centre)
            walls = [LineWall(wall_points[k], w.normal, name=w.name)
                     for k, w in enumerate(walls)]
            stage = Simulation(Scene(
                Particles(particles.shapes, particles.shape_index, pos, ang,
                          density=particles.density), law, walls,
                [ContactFriction(friction), LocalDamping(0.7)]))
            stage.run(int(precompress_steps), progress=progress)
            precompress_stages += 1
            pos, ang = stage.state.positions.copy(), stage.state.angles.copy()
            w_, h_ = (wall_points[1, 0] - wall_points[3, 0], wall_points[2, 1] - wall_points[0, 1])
            s_max = max(stage.wall_force("top")[1] / w_, stage.wall_force("right")[0] / h_)
            z = stage.coordination_number()
            if log is not None:
                log(f"compressed_box: pre-compression stage {precompress_stages}, "
                    f"z = {z:.3f}, max wall stress / p = {s_max / pressure:.4f}")
            if z > precompress_z or s_max > 0.25 * pressure:
                break
        particles = Particles(particles.shapes, particles.shape_index, pos, ang,
                              density=particles.density)
    probe = Simulation(Scene(particles, law, walls, []))
    max_speed = wall_speed * size / probe.dt
    gain_speed = servo_speed * size / probe.dt

    def extent(sim):
        p = sim.walls.point
        return p[1, 0] - p[3, 0], p[2, 1] - p[0, 1]

    w0, h0 = extent(probe)
    effects = [ContactFriction(friction), LocalDamping(0.7),
               WallServo("top", pressure * w0, gain_speed / (pressure * w0), max_speed),
               WallServo("right", pressure * h0, gain_speed / (pressure * h0), max_speed)]
    sim = Simulation(Scene(particles, law, walls, effects))
    steps = 0
    converged = False
    ratio = np.inf
    while steps < max_steps:
        sim.run(check_every, progress=progress)
        steps += check_every
        w, h = extent(sim)
        sim.set_servo_target("top", pressure * w)
        sim.set_servo_target("right", pressure * h)
        sy = sim.wall_force("top")[1] / w
        sx = sim.wall_force("right")[0] / h
        e = sim.energy()
        ratio = e["kinetic"] / max(e["elastic"], 1e-300)
        if log is not None:
            log(f"compressed_box: step {steps}, stress_xx/p = {sx / pressure:.4f}, "
                f"stress_yy/p = {sy / pressure:.4f}, kinetic/elastic = {ratio:.3g}, "
                f"z = {sim.coordination_number():.3f}")
        if (abs(sy / pressure - 1.0) < tolerance and abs(sx / pressure - 1.0) < tolerance
                and ratio < kinetic_tolerance):
            converged = True
            break
    if checkpoint is not None:
        sim.save_checkpoint(checkpoint)
    out = Particles(particles.shapes, sim.bodies.shape, sim.state.positions, sim.state.angles,
                    density=particles.density)
    names = ["bottom", "right", "top", "left"]
    new_walls = [LineWall(sim.walls.point[k], sim.walls.normal[k], name=names[k]) for k in range(4)]
    info = dict(steps=steps, coordination_number=sim.coordination_number(),
                stress_xx=float(sx), stress_yy=float(sy), kinetic_over_elastic=float(ratio),
                converged=converged, precompress_stages=precompress_stages)
    return out, new_walls, info
