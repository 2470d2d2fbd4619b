import numba
import numpy as np
import pytest

from dembench.engine import (ContactDamping, ContactFriction, ContactLaw, Gravity,
                             InstabilityError, LineWall, LocalDamping, Particles, Scene,
                             SegmentWall, Simulation, Trigger, WallServo, WallVelocity)
from dembench.engine import kernels as K
from dembench.geometry import ShapeTable, pentagon
from dembench.packing import lattice_box

EFFECTS = [Gravity(), ContactFriction(0.5), ContactDamping(0.4), LocalDamping(0.3)]


def pile(n=150, seed=0, effects=EFFECTS, skin=None, speed=0.3, parallel=None):
    particles, walls = lattice_box(n, 0.01, spacing=1.05, size_spread=0.3, seed=seed,
                                   speed=speed)
    return Simulation(Scene(particles, ContactLaw(1e7), walls[:2] + walls[3:], list(effects)),
                      skin=skin, parallel=parallel)


def state(sim):
    st = sim.state
    return np.concatenate([st.positions.ravel(), st.angles, st.velocities.ravel(), st.spins])


# ------------------------------------------------------------------ bad input

def single(**kw):
    shapes = ShapeTable.from_polygons([pentagon(0.01)])
    return Particles(shapes, [0], [[0.0, 0.0]], **kw)


@pytest.mark.parametrize("make, match", [
    (lambda: single(density=-1.0), "density"),
    (lambda: single(density=0.0), "density"),
    (lambda: ContactLaw(0.0), "normal_stiffness"),
    (lambda: ContactLaw(-1e7), "normal_stiffness"),
    (lambda: ContactFriction(-0.1), "ContactFriction.coefficient"),
    (lambda: ContactFriction(0.5, stiffness_ratio=1.5), "stiffness_ratio"),
    (lambda: ContactDamping(0.0), r"restitution .*\(0, 1\]"),
    (lambda: ContactDamping(1.2), r"restitution .*\(0, 1\]"),
    (lambda: LocalDamping(1.0), "LocalDamping.coefficient"),
    (lambda: LineWall((0, 0), (0, 0)), "normal"),
    (lambda: WallServo("top", 1.0, -1.0, 1.0), "gain"),
])
def test_bad_parameters_name_themselves(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_time_step_above_critical_is_rejected():
    scene = Scene(single(), ContactLaw(1e7), [LineWall((0, -1), (0, 1))], [])
    crit = Simulation(scene).critical_dt
    with pytest.raises(ValueError, match=r"dt = .* allowed range \(0, "):
        Simulation(scene, dt=1.01 * crit)
    Simulation(scene, dt=crit)


def test_overlapping_creation_is_refused_before_any_step():
    shapes = ShapeTable.from_polygons([pentagon(0.01)])
    p = Particles(shapes, [0, 0], [[0.0, 0.0], [0.003, 0.0]])
    with pytest.raises(ValueError, match=r"initial state refused: overlap of particles 0 and 1"):
        Simulation(Scene(p, ContactLaw(1e7)))


def test_unknown_wall_name():
    with pytest.raises(ValueError, match="no such wall"):
        Simulation(Scene(single(), ContactLaw(1e7), [LineWall((0, -1), (0, 1), name="floor")],
                         [WallVelocity("top", (0, 0))]))


# ------------------------------------------------------------------ invariants

def test_deterministic_across_runs_thread_counts_and_kernel_variants():
    before = numba.get_num_threads()
    results = []
    try:
        for threads, parallel in ((1, True), (numba.config.NUMBA_NUM_THREADS, True), (1, False),
                                  (1, True)):
            numba.set_num_threads(threads)
            sim = pile(parallel=parallel)
            sim.run(600)
            results.append(state(sim))
    finally:
        numba.set_num_threads(before)
    for r in results[1:]:
        assert np.array_equal(results[0], r)


def test_results_do_not_depend_on_skin():
    """Friction history is carried across neighbour-list rebuilds exactly."""
    a = pile(skin=1e-4)
    b = pile(skin=3e-3)
    a.run(800)
    b.run(800)
    assert a.neighbours.n_rebuilds > 5 * b.neighbours.n_rebuilds
    assert np.array_equal(state(a), state(b))


def test_absent_effect_equals_effect_at_zero_magnitude():
    a = pile(effects=[ContactFriction(0.5), ContactDamping(0.5)])
    b = pile(effects=[Gravity((0.0, 0.0)), ContactFriction(0.5), ContactDamping(0.5),
                      LocalDamping(0.0)])
    a.run(500)
    b.run(500)
    np.testing.assert_allclose(state(a), state(b), rtol=0, atol=1e-15)


def test_energy_balance_with_all_dissipation():
    sim = pile(n=120)
    sim.run(3000)
    e = sim.energy()
    lost = e["friction_loss"] + e["viscous_loss"] + e["local_damping_loss"]
    assert lost > 0.1 * abs(sim.initial_energy)
    assert abs(e["balance_error"]) < 1.5e-4 * lost        # measured 5.1e-5, margin 3x


def test_moving_and_servo_walls_do_work():
    particles, walls = lattice_box(100, 0.01, spacing=1.02, seed=2)
    sim = Simulation(Scene(particles, ContactLaw(1e7), walls,
                           [ContactFriction(0.3), ContactDamping(0.5),
                            WallVelocity("top", (0.0, -0.05)),
                            WallServo("right", 500.0, 1e-3, 0.05)]))
    sim.run(4000)
    e = sim.energy()
    assert e["wall_work"] > 0
    # measured 1.5e-4, margin 3x; 1.5e-2 before the walls' share of friction and
    # dashpot losses was booked against their velocity
    assert abs(e["balance_error"]) < 4.5e-4 * e["wall_work"]
    assert sim.wall_force("top")[1] > 0


def test_segment_wall_supports_a_particle_and_its_end_is_a_corner():
    shapes = ShapeTable.from_polygons([pentagon(0.01)])
    p = Particles(shapes, [0, 0], [[0.0, 0.006], [0.05, 0.006]])
    floor = SegmentWall((-0.02, 0.0), (0.02, 0.0), thickness=0.01, name="floor")
    sim = Simulation(Scene(p, ContactLaw(1e7), [floor], [Gravity(), ContactDamping(0.3)]))
    sim.run(20000)
    # resting face down on the segment at the depth where c S |AB| = m g
    shape, face = shapes.local_vertices[0, :5], float(shapes.max_edge[0])
    depth = sim.bodies.mass[0] * 9.81 / (1e7 / shapes.equivalent_diameter[0] ** 2 * face) / face
    # measured 2.9e-11 m and 7e-12, margins 3x
    assert sim.state.positions[0, 1] == pytest.approx(-shape[:, 1].min() - depth, abs=1e-10)
    assert sim.wall_force("floor")[1] == pytest.approx(-sim.bodies.mass[0] * 9.81, rel=3e-11)
    # beyond its end nothing touches it: free fall, exact for the leapfrog up to
    # round-off (measured 8e-14, margin 3x)
    assert sim.state.positions[1, 1] == pytest.approx(0.006 - 0.5 * 9.81 * sim.time ** 2, rel=3e-13)


# ------------------------------------------------------------------ neighbour search

def test_verlet_pairs_match_brute_force_for_size_ratio_10(rng):
    n = 600
    pos = rng.uniform(0, 1, (n, 2))
    radius = np.where(rng.uniform(size=n) < 0.1, 0.05, 0.005)
    skin = 0.002
    cell = 2 * radius.max() + skin
    x0, y0 = pos.min(axis=0) - 1e-9
    nx, ny = [int(e / cell) + 1 for e in np.ptp(pos, axis=0) + 2e-9]
    pairs = K.verlet_pairs(pos, radius, skin, x0, y0, cell, nx, ny)
    d = np.hypot(*(pos[:, None] - pos[None]).transpose(2, 0, 1))
    i, j = np.nonzero(np.triu(d < radius[:, None] + radius[None] + skin, 1))
    np.testing.assert_array_equal(pairs, np.column_stack([i, j]))


def test_polydisperse_10_to_1_runs():
    shapes = ShapeTable.from_polygons([pentagon(0.002), pentagon(0.02)])
    small = [[x, y] for x in np.arange(-0.03, 0.03, 0.004) for y in (0.03, 0.034)]
    big = [[-0.025, 0.012], [0.0, 0.012], [0.025, 0.012]]
    p = Particles(shapes, [1] * 3 + [0] * len(small), big + small)
    walls = [LineWall((0, 0), (0, 1)), LineWall((-0.04, 0), (1, 0)), LineWall((0.04, 0), (-1, 0))]
    sim = Simulation(Scene(p, ContactLaw(1e7), walls,
                           [Gravity(), ContactFriction(0.4), ContactDamping(0.3)]))
    sim.run(6000)
    assert np.all(np.isfinite(state(sim)))
    assert sim.state.positions[:, 1].min() > 0


# ------------------------------------------------------------------ run loop, checkpoints, guard

def test_triggers_fire_on_their_steps():
    sim = pile(n=20)
    seen = []
    sim.run(50, triggers=[Trigger(10, lambda s: seen.append(s.step))])
    assert seen == [10, 20, 30, 40, 50]


def test_checkpoint_restart_is_bit_identical(tmp_path):
    ref = pile()
    ref.run(1000)
    sim = pile()
    sim.run(400, checkpoint=tmp_path / "c.npz", checkpoint_every=200)
    resumed = Simulation.from_checkpoint(tmp_path / "c.npz")
    assert resumed.step == 400
    resumed.run(600)
    assert np.array_equal(state(ref), state(resumed))
    assert resumed.energy()["friction_loss"] == ref.energy()["friction_loss"]


def test_checkpoint_resumed_with_another_skin_rebuilds_with_it_and_gives_the_same_state(tmp_path):
    sim = pile()
    sim.run(400, checkpoint=tmp_path / "c.npz", checkpoint_every=200)
    rebuilds = {}
    ends = {}
    for factor in (1.0, 0.25, 4.0):
        resumed = Simulation.from_checkpoint(tmp_path / "c.npz", skin=factor * sim.skin)
        assert resumed.skin == factor * sim.skin
        before = resumed.neighbours.n_rebuilds
        resumed.run(600)
        rebuilds[factor] = resumed.neighbours.n_rebuilds - before
        ends[factor] = state(resumed)
    # a smaller skin rebuilds more often, a larger one less: the list follows the new skin
    assert rebuilds[0.25] > rebuilds[1.0] > rebuilds[4.0]
    # the skin only decides which pairs are looked at: the result is bitwise the same
    assert np.array_equal(ends[0.25], ends[1.0]) and np.array_equal(ends[4.0], ends[1.0])


def test_guard_stops_a_violent_impact_and_keeps_the_checkpoint(tmp_path):
    shapes = ShapeTable.from_polygons([pentagon(0.01)])
    p = Particles(shapes, [0, 0], [[0.0, 0.0], [0.0105, 0.0]])
    sim = Simulation(Scene(p, ContactLaw(1e7)), guard_overlap_fraction=0.1)
    sim.state.velocities[1, 0] = -0.09 * sim.bodies.size[1] / sim.dt  # just below the step guard
    path = tmp_path / "c.npz"
    sim.save_checkpoint(path)
    with pytest.raises(InstabilityError, match=r"step \d+: overlap of particles 0 and 1"):
        sim.run(100, checkpoint=path, checkpoint_every=1000)
    back = Simulation.from_checkpoint(path)
    assert back.step == 0


def test_step_guard_stops_a_particle_that_could_cross_a_contact_in_one_step():
    shapes = ShapeTable.from_polygons([pentagon(0.01)])
    p = Particles(shapes, [0, 0], [[0.0, 0.0], [0.05, 0.0]], velocities=[[0, 0], [-1.0, 0]],
                  spins=[0.0, 0.0])
    sim = Simulation(Scene(p, ContactLaw(1e7)))
    sim.run(10)
    sim.state.velocities[1, 0] = -0.15 * sim.bodies.size[1] / sim.dt  # 0.15 of its size per step
    with pytest.raises(InstabilityError, match=r"step 11: particle 1 moves 0\.15 of its size "
                                               r"in one step \(limit guard_step_fraction"):
        sim.run(1)
    with pytest.raises(ValueError, match=r"guard_step_fraction = 0: allowed range \(0, 1\]"):
        Simulation(Scene(p, ContactLaw(1e7)), guard_step_fraction=0)


KN, SIZE, MU, G = 1e7, 0.01, 0.2, 9.81


def block_on_floor(effects, velocity=(0.0, 0.0), floor_name="floor"):
    """A pentagon resting face down at its equilibrium overlap on a floor; (sim, mass).

    mu = 0.2 keeps it from rocking when friction acts at its base.
    """
    shapes = ShapeTable.from_polygons([pentagon(SIZE)])
    base = -float(shapes.local_vertices[0, :5, 1].min())
    face = float(shapes.max_edge[0])
    mass = Particles(shapes, [0], [[0.0, 0.0]]).mass[0]
    depth = mass * G / (KN / SIZE ** 2 * face) / face      # c S |AB| = m g, S = face depth
    p = Particles(shapes, [0], [[0.0, base - depth]], velocities=[velocity])
    floor = LineWall((0, 0), (0, 1), name=floor_name)
    return Simulation(Scene(p, ContactLaw(KN), [floor], [Gravity(), ContactFriction(MU)]
                            + list(effects))), mass


def test_block_on_a_belt_loses_half_the_belt_work_to_friction():
    """A block set down on a belt moving at v: friction dissipates m v^2 / 2.

    The belt's impulse m v (the block ends co-moving) at speed v does work m v^2,
    half of which becomes kinetic energy: a check of friction booked against the
    *relative* velocity of a moving wall.
    """
    v = 0.02
    sim, mass = block_on_floor([WallVelocity("floor", (v, 0.0))])
    sim.run(int(2.0 * v / (MU * G) / sim.dt))     # slipping ends at v / (mu g)
    e = sim.energy()
    # measured 1.9e-3 and 3.0e-6, margins 3x
    assert e["friction_loss"] == pytest.approx(0.5 * mass * v ** 2, rel=6e-3)
    assert abs(e["balance_error"]) < 1e-5 * mass * v ** 2


def test_sliding_block_stops_after_v2_over_2_mu_g_and_loses_its_kinetic_energy():
    """A block launched at v0 on a fixed floor: distance v0^2 / (2 mu g), loss m v0^2 / 2."""
    v0 = 0.05
    sim, mass = block_on_floor([], velocity=(v0, 0.0))
    losses = []
    sim.run(int(1.5 * v0 / (MU * G) / sim.dt), triggers=[
        Trigger(10, lambda s: losses.append(s.energy()["friction_loss"]))])
    k0 = 0.5 * mass * v0 ** 2
    # measured 9.4e-5 and 4.0e-4, margins 3x
    assert sim.state.positions[0, 0] == pytest.approx(v0 ** 2 / (2.0 * MU * G), rel=3e-4)
    assert sim.energy()["friction_loss"] == pytest.approx(k0, rel=1.2e-3)
    assert np.all(np.diff(losses) > -1e-6 * k0)        # dissipation, up to O(dt^2) wiggles
