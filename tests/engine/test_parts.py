"""The engine's parts: triggers, variants, the neighbour list's capacity, effects by name, checks."""

import numpy as np
import pytest

from dembench.checks import check_range
from dembench.engine import (At, ContactFriction, ContactLaw, Effect, Gravity, LineWall,
                             Periodic, Ramp, Scene, Simulation, State, Trigger, WallServo,
                             WallVelocity, When, effect_types)
from dembench.engine.effects import effect_from_dict
from dembench.packing import lattice_box


def _pile(effects=(Gravity(), ContactFriction(0.5))):
    particles, walls = lattice_box(30, 0.01, spacing=1.05, seed=2, speed=0.2)
    return Simulation(Scene(particles, ContactLaw(1e7), walls, list(effects)), parallel=False)


def test_triggers_fire_periodically_at_a_step_and_on_a_condition():
    sim = _pile()
    seen = {"periodic": [], "at": [], "when": []}
    sim.run(40, triggers=[Trigger(Periodic(10, phase=3), lambda s: seen["periodic"].append(s.step)),
                          Trigger(At(17), lambda s: seen["at"].append(s.step)),
                          Trigger(When(lambda s: s.step % 15 == 0),
                                  lambda s: seen["when"].append(s.step))])
    assert seen == {"periodic": [3, 13, 23, 33], "at": [17], "when": [15, 30]}


def test_run_until_stops_at_the_first_step_the_condition_holds():
    sim = _pile()
    y0 = sim.state.positions[:, 1].mean()
    sim.run(10_000, until=When(lambda s: y0 - s.state.positions[:, 1].mean() > 1e-4))
    assert sim.step < 10_000
    assert y0 - sim.state.positions[:, 1].mean() > 1e-4


def test_ramp_takes_the_value_at_the_middle_of_each_step_or_block():
    r = Ramp(0.0, 2.0, 10)
    assert [r(s) for s in (0, 4, 9, 10, 50)] == [0.1, 0.9, 1.9, 2.0, 2.0]
    b = Ramp(0.0, 1.0, 400, block=100)
    assert b(0) == b(99) == 50 / 400 and b(100) == 150 / 400 and b(400) == 1.0
    assert Ramp(1.0, 3.0, 0)(0) == 3.0
    with pytest.raises(ValueError, match="Ramp.steps"):
        Ramp(0.0, 1.0, -1)


def test_wall_velocity_scaled_by_a_ramp_moves_the_wall_by_the_integral_of_the_ramp():
    particles, walls = lattice_box(20, 0.01, spacing=1.05, seed=2)
    v = 1e-3
    sim = Simulation(Scene(particles, ContactLaw(1e7), walls,
                           [WallVelocity("top", (0.0, -v), Ramp(0.0, 1.0, 40))]), parallel=False)
    y0 = sim.walls.point[2, 1]
    sim.run(40)
    # sum over steps of (s + 1/2) / 40 = 20 steps at full speed
    assert sim.walls.point[2, 1] - y0 == pytest.approx(-20 * v * sim.dt, rel=1e-12)
    assert sim.walls.velocity[2, 1] == -v


def test_the_neighbour_list_reallocates_when_its_capacity_is_exceeded():
    sim = _pile()
    nl = sim.neighbours
    assert nl.contacts.capacity >= len(nl.pairs) and nl.contacts.reallocations == 1
    nl.contacts.resize(nl.contacts.capacity + 1)
    assert nl.overflow and nl.contacts.reallocations == 2
    assert nl.contacts.capacity >= int(1.3 * (len(nl.pairs)))
    nl.contacts.resize(3)
    assert not nl.contacts.overflow


def test_contact_counts_and_kinetic_energies_agree_with_a_loop_over_the_contacts():
    sim = _pile()
    sim.run(4000)                      # settling: still moving, mostly touching
    nl, st, b = sim.neighbours, sim.state, sim.bodies
    naive = np.zeros(sim.n, dtype=int)
    for (i, j), overlap in zip(nl.pairs, nl.contacts["overlap"]):
        if overlap > 0.0:
            naive[i] += 1
            naive[j] += 1
    for (i, _), overlap in zip(nl.wall_pairs, nl.wall_contacts["overlap"]):
        naive[i] += overlap > 0.0
    assert naive.sum() > sim.n          # a pile: most particles touch two or more
    np.testing.assert_array_equal(nl.contact_counts(), naive)
    assert [nl.contacts_of(i) for i in range(sim.n)] == list(naive)
    e = sim.energy()
    assert e["kinetic"] > 0.0
    ke = [0.5 * np.dot(v, v) / m + 0.5 * w * w / j
          for v, w, m, j in zip(st.velocities, st.spins, b.inv_mass, b.inv_inertia)]
    np.testing.assert_allclose(sim.kinetic_energies(), ke, rtol=1e-14)
    assert sim.kinetic_energies().sum() == pytest.approx(e["kinetic"], rel=1e-12)


def test_effects_are_found_by_name_and_checkpoint_their_current_setting():
    assert {"Gravity", "ContactFriction", "ContactDamping", "LocalDamping", "WallVelocity",
            "WallServo", "MembranePressure"} <= set(effect_types())
    assert all(issubclass(c, Effect) for c in effect_types().values())
    w = WallVelocity("top", (0.0, -1.0), Ramp(0.0, 1.0, 100, block=10))
    assert effect_from_dict(w.to_dict()) == w
    particles, walls = lattice_box(20, 0.01, spacing=1.05, seed=2)
    sim = Simulation(Scene(particles, ContactLaw(1e7), walls,
                           [WallServo("top", 5.0, 1e-3, 1e-3)]), parallel=False)
    op = sim.effect(WallServo, "top")
    op.target_force = 7.0
    assert op.config() == WallServo("top", 7.0, 1e-3, 1e-3)
    assert sim.effect("WallServo", "right") is None and sim.effect(Gravity) is None
    with pytest.raises(ValueError, match="WallServo.target_force"):
        op.target_force = -1.0


def test_an_effect_named_twice_or_a_wall_driven_twice_is_refused():
    with pytest.raises(ValueError, match="Gravity named more than once"):
        _pile([Gravity(), Gravity()])
    particles, walls = lattice_box(20, 0.01, spacing=1.05, seed=2)
    with pytest.raises(ValueError, match="driven twice"):
        Simulation(Scene(particles, ContactLaw(1e7), walls,
                         [WallVelocity("top", (0, 0)), WallServo("top", 1.0, 1.0, 1.0)]))


def test_state_is_the_simulation_arrays_and_copies_on_request():
    sim = _pile()
    snap = sim.state.copy()
    sim.run(5)
    assert isinstance(sim.state, State) and sim.state.step == 5 and snap.step == 0
    assert not np.array_equal(snap.positions, sim.state.positions)
    assert sim.state.finite()


@pytest.mark.parametrize("kw, match", [
    (dict(value=0.0, low=0.0, low_open=True), r"x = 0.0: allowed range \(0, inf\)"),
    (dict(value=1.0, low=0.0, high=1.0, high_open=True), r"allowed range \[0, 1\)"),
    (dict(value=float("nan"), low=0.0), "allowed range"),
    (dict(value=2.5, low=1, integer=True), "integers in"),
    (dict(value="a"), "must be a number"),
    (dict(value="1"), "must be a number"),
    (dict(value=True), "must be a number"),
])
def test_check_range_names_the_parameter_and_the_range(kw, match):
    with pytest.raises(ValueError, match=match):
        check_range("x", **kw)


def test_line_wall_moved_keeps_its_description():
    w = LineWall((0.0, 0.0), (0.0, 2.0), 0.3, "floor")
    m = w.moved_to((1.0, 0.5))
    assert m.name == "floor" and m.friction == 0.3 and np.array_equal(m.point, [1.0, 0.5])


def test_the_array_inventory_holds_every_array_of_the_parts_once():
    sim = _pile()
    sim.run(50, progress=False)
    parts = sim.arrays()
    assert tuple(parts) == Simulation.ARRAY_PARTS
    held = [a for arrays in parts.values() for a in arrays.values()]
    for obj in (sim.state, sim.bodies, sim.walls, sim.neighbours):
        for name, v in vars(obj).items():
            if isinstance(v, np.ndarray):
                assert any(v is a for a in held), name
    for k in ("friction_force", "friction_work"):
        assert parts["effects"][f"args.{k}"] is getattr(sim.args, k)
    assert parts["pair_contacts"]["neighbours.contacts.force"] is sim.neighbours.contacts.arrays["force"]

    def root(a):
        while isinstance(a.base, np.ndarray):
            a = a.base
        return a

    buffers = {id(root(a)): root(a).nbytes for a in held}
    nbytes = sim.nbytes_by_part()
    assert sum(nbytes.values()) == sum(buffers.values())
    # the bodies' density is the scene's: counted once, with the particles
    assert sim.bodies.density is sim.scene.particles.density
    assert nbytes["scene"] == sum(a.nbytes for k, a in parts["scene"].items()
                                  if k != "scene.particles.density")


def test_wrapped_kernels_see_every_call_and_change_no_bit():
    from dembench._numba import runs_parallel

    plain, timed = _pile(), _pile()
    calls = {}

    def wrap(f, name):
        def wrapper(*a):
            calls[name] = calls.get(name, 0) + 1
            return f(*a)
        wrapper.__wrapped__ = f
        return wrapper

    assert set(timed.kernels) >= {"pair_forces", "kick_drift", "verlet_pairs", "carry_history",
                                  "reduce_wall_loads"}
    saved = dict(timed.kernels)
    for name, f in saved.items():
        timed.kernels[name] = wrap(f, name)
    assert runs_parallel(timed.kernels["pair_forces"]) == runs_parallel(saved["pair_forces"])
    r0 = timed.neighbours.n_rebuilds
    plain.run(300, progress=False)
    timed.run(300, progress=False)
    rebuilds = timed.neighbours.n_rebuilds - r0
    assert rebuilds > 0
    assert calls["kick_drift"] == calls["pair_forces"] == calls["gather_kick"] == 300
    assert calls["verlet_pairs"] == rebuilds and calls["carry_history"] == 2 * rebuilds
    assert calls["reduce_wall_loads"] >= 300
    for name in ("positions", "angles", "velocities", "spins", "forces", "torques"):
        assert np.array_equal(getattr(plain.state, name), getattr(timed.state, name)), name
    timed.kernels.update(saved)
    assert timed.kernels["pair_forces"] is saved["pair_forces"]
