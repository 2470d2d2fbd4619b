"""How a simulation's step kernels run: one thread, all threads, or the faster of the two."""

import itertools
import types

import numba
import numpy as np
import pytest

from dembench import _numba
from dembench.engine import kernels as K


class Clock:
    """A fake perf_counter that the fake kernels advance by their cost."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def fake_kernel(clock, cost, calls):
    """A dual kernel whose parallel variant costs cost[threads it runs on] of fake time."""
    def variant(name):
        def run(x):
            t = numba.get_num_threads() if name == "parallel" else 1
            calls.append((name, t))
            clock.now += cost[t]
            return (name, t, x)
        return run
    return types.SimpleNamespace(serial=variant("serial"), parallel=variant("parallel"))


@pytest.fixture(autouse=True)
def restore_thread_count():
    before = numba.get_num_threads()
    yield
    numba.set_num_threads(before)


@pytest.fixture
def fake_choice(monkeypatch):
    """make(cost, free_cores) -> (choice, kernel, calls): a ThreadChoice over one
    ``fake_kernel`` on a fake clock, with 2 numba threads; ``free_cores`` as the
    choice's (default: not known, so the choice goes by its times alone)."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads")
    clock = Clock()
    monkeypatch.setattr(_numba.time, "perf_counter", clock)
    numba.set_num_threads(2)

    def make(cost, free_cores=lambda: None):
        calls = []
        choice = _numba.ThreadChoice(free_cores)
        return choice, choice.kernel(fake_kernel(clock, cost, calls)), calls
    return make


def steps(choice, kernel, n):
    """n steps of a simulation whose only step kernel is ``kernel``; its results."""
    out = []
    for k in range(n):
        choice.start_step()
        out.append(kernel(k))
        choice.end_step()
    return out


def test_thread_choice_follows_the_faster_way_and_probes_the_other(fake_choice):
    cost = {1: 1.0, 2: 3.0}                   # two threads collapsed, as under load
    choice, f, calls = fake_choice(cost)
    P = choice.PROBE
    assert [r[2] for r in steps(choice, f, 4 * P)] == list(range(4 * P))  # each its own result
    assert not choice.parallel                # the probe found one thread faster
    assert not _numba.runs_parallel(f)
    assert numba.get_num_threads() == 2
    # 3 x slower: the next probe of two threads comes after twice the period, and is
    # given up once it has cost SLOWER x the last PROBE steps on one thread
    n = len(calls)
    steps(choice, f, 2 * choice.PERIOD + 2 * P)
    probes = [t == 2 for _, t in calls[n:]]
    assert not any(probes[:2 * choice.PERIOD - 3 * P])
    assert sum(probes) == int(choice.SLOWER * P * cost[1] / cost[2]) + 1
    assert not choice.parallel and choice._period == 4 * choice.PERIOD
    cost[2] = 0.5                             # the load went away
    steps(choice, f, 4 * choice.PERIOD + 4 * P)
    assert choice.parallel and _numba.runs_parallel(f)
    assert all(name == "parallel" for name, _ in calls)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_thread_choice_compares_against_the_steps_on_both_sides_of_a_probe(monkeypatch):
    """A machine getting faster during a probe must not make the probed way look faster."""
    clock = Clock()
    monkeypatch.setattr(_numba.time, "perf_counter", clock)
    numba.set_num_threads(2)
    choice = _numba.ThreadChoice(lambda: None)
    calls = []

    def kernel(k):
        t = numba.get_num_threads()
        # two threads 1.25 x as fast, on a machine whose steps get shorter by 3 % each
        clock.now += (1.0 - 0.03 * len(calls)) * (0.8 if t == 2 else 1.0)
        calls.append(t)
        return t

    f = choice.kernel(types.SimpleNamespace(parallel=kernel, serial=kernel))
    # the first step (not counted), PROBE steps, the probe with its switching step,
    # the steps after it with theirs
    steps(choice, f, 3 * choice.PROBE + 3)
    assert calls.count(1) == choice.PROBE + 1 and choice._phase == "run"
    assert len(choice._probe) == len(choice._before) == choice.PROBE   # decided
    # against the steps before it alone, the probe would have won (0.625 vs 0.716)
    assert choice.parallel


def test_thread_choice_reprobes_soon_when_the_chosen_way_slows_down(fake_choice):
    cost = {1: 1.0, 2: 0.5}                   # two threads twice as fast: idle cores
    choice, f, _ = fake_choice(cost)
    steps(choice, f, 8 * choice.MAX_PERIOD)
    assert choice.parallel and choice._period == choice.MAX_PERIOD
    cost[2] = 4.0                             # another process takes a core
    steps(choice, f, choice.PERIOD + 4 * choice.PROBE)
    assert not choice.parallel                # long before MAX_PERIOD steps


def test_thread_choice_keeps_one_thread_unless_all_are_faster_by_the_margin(fake_choice):
    choice, f, calls = fake_choice({1: 1.0, 2: 0.95})   # 5 % faster
    steps(choice, f, 10 * choice.PERIOD)
    assert not choice.parallel
    # two threads only while probed (every PERIOD: two threads, faster but not by the
    # margin, ran shorter steps than the chosen way): PROBE steps and a switching step
    last = [t for _, t in calls[-5 * choice.PERIOD:]]
    assert last.count(2) <= 5 * (choice.PROBE + 1)


def test_thread_choice_probes_a_way_that_keeps_losing_ever_less_often(fake_choice):
    choice, f, calls = fake_choice({1: 1.0, 2: 0.8})    # 1.25 x: < SLOWER
    steps(choice, f, 8 * choice.MAX_PERIOD)
    assert choice.parallel and choice._period == choice.MAX_PERIOD
    last = [t for _, t in calls[-4 * choice.MAX_PERIOD:]]
    assert last.count(1) <= 4 * (choice.PROBE + 1)


def test_thread_choice_reprobes_soon_when_the_chosen_way_falls_behind_the_loser(fake_choice):
    """Two threads 1.2 x as fast; a load slows them by 1.45 x, less than SLOWER, but
    to 1.2 x slower than one thread was: found within PERIOD steps, not MAX_PERIOD."""
    cost = {1: 1.0, 2: 1.0 / 1.2}
    choice, f, _ = fake_choice(cost)
    steps(choice, f, 8 * choice.MAX_PERIOD)
    assert choice.parallel and choice._period == choice.MAX_PERIOD
    cost[2] *= 1.45
    steps(choice, f, choice.PERIOD + 4 * choice.PROBE)
    assert not choice.parallel


def probe_starts(choice, f, n):
    """Run n steps; the first step of each stretch on all threads, counted from 0."""
    starts, before = [], False
    for k in range(n):
        steps(choice, f, 1)
        if choice.running_parallel and not before:
            starts.append(k)
        before = choice.running_parallel
    return starts


def test_a_busy_machine_puts_the_probes_of_all_threads_off(fake_choice):
    """Other processes on the cores: start on one thread and probe all threads only
    after MAX_PERIOD steps, twice as long after each probe that lost; once cores are
    free, at the next check; when the load comes back, after MAX_PERIOD steps again."""
    cost = {1: 1.0, 2: 3.0}
    free = [1]
    choice, f, calls = fake_choice(cost, lambda: free[0])
    assert not choice.parallel and not choice.running_parallel
    first = probe_starts(choice, f, 8 * choice.MAX_PERIOD)
    assert len(first) == 3 and not choice.parallel
    assert choice.MAX_PERIOD <= first[0] < choice.MAX_PERIOD + 2 * choice.PROBE
    for gap, periods in zip(np.diff(first), (2, 4)):     # probe to probe, a give-up between
        assert periods * choice.MAX_PERIOD < gap < periods * choice.MAX_PERIOD + 2 * choice.PROBE
    free[0], cost[2] = 2, 0.5                 # the load went away
    steps(choice, f, choice.PERIOD + 3 * choice.PROBE)
    assert choice.parallel
    steps(choice, f, 2 * choice.MAX_PERIOD)
    free[0], cost[2] = 1, 3.0                 # and came back
    steps(choice, f, choice.PERIOD + 4 * choice.PROBE)
    assert not choice.parallel
    again = probe_starts(choice, f, 2 * choice.MAX_PERIOD)
    # MAX_PERIOD steps after the switch to one thread, which came within the last stretch
    window = choice.PERIOD + 4 * choice.PROBE
    assert again and choice.MAX_PERIOD - window < again[0] <= choice.MAX_PERIOD


def test_all_threads_beat_a_niced_load_at_the_first_probe_on_a_busy_machine(fake_choice):
    """The runnable count does not see that the other process is niced."""
    choice, f, _ = fake_choice({1: 1.0, 2: 0.5}, lambda: 1)
    assert not choice.parallel
    steps(choice, f, choice.MAX_PERIOD + 3 * choice.PROBE)
    assert choice.parallel


@pytest.mark.parametrize("step_s, most", [(1.0, None), (1e-4, 3)])
def test_a_busy_machine_is_asked_again_after_period_steps_or_check_interval(fake_choice,
                                                                           step_s, most):
    asked = []

    def free():
        asked.append(1)
        return 1
    choice, f, _ = fake_choice({1: step_s, 2: 3 * step_s}, free)
    steps(choice, f, choice.MAX_PERIOD - 1)
    if most is None:                          # every PERIOD steps, and once at the start
        assert len(asked) == choice.MAX_PERIOD // choice.PERIOD
    else:                                     # 0.25 s is 2500 steps: the busy period's probe first
        assert len(asked) == 2


def test_free_cores_counts_the_runnable_threads_of_other_processes(tmp_path, monkeypatch):
    import os
    import subprocess
    import sys

    loadavg = tmp_path / "loadavg"
    loadavg.write_text("0.50 0.40 0.30 3/120 4242\n")
    tasks = tmp_path / "task"
    for tid, state in ((11, "R"), (12, "S"), (13, "R")):
        (tasks / str(tid)).mkdir(parents=True)
        (tasks / str(tid) / "stat").write_text(f"{tid} (a (odd) name) {state} 1 1 1 0 -1\n")
    monkeypatch.setattr(_numba, "LOADAVG", str(loadavg))
    monkeypatch.setattr(_numba, "OWN_TASKS", str(tasks))
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    assert _numba.free_cores() == 1           # 3 runnable, 2 of them ours
    monkeypatch.setattr(os, "cpu_count", lambda: 8)
    assert _numba.free_cores() == 6           # enough free whoever the other 2 are
    monkeypatch.setattr(_numba, "LOADAVG", str(tmp_path / "missing"))
    assert _numba.free_cores() is None
    monkeypatch.undo()
    if _numba.free_cores() is None:
        pytest.skip("no /proc here")
    spinner = subprocess.Popen([sys.executable, "-c", "print('spinning', flush=True)\n"
                                "while True: pass"], stdout=subprocess.PIPE, text=True)
    try:
        assert spinner.stdout.readline().strip() == "spinning"
        assert _numba.free_cores() <= (os.cpu_count() or 1) - 1
    finally:
        spinner.kill()
        spinner.wait()


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_a_run_sets_the_one_thread_count_once_and_restores_it_at_the_end(monkeypatch):
    from dembench.engine import ContactLaw, Scene, Simulation
    from dembench.packing import lattice_box

    numba.set_num_threads(2)
    particles, walls = lattice_box(K.ADAPTIVE_MIN_PARTICLES, 0.01, spacing=1.05, seed=0)
    sim = Simulation(Scene(particles, ContactLaw(1e7), walls, []), parallel=None)
    choice = sim.thread_choice
    choice.parallel = choice.running_parallel = False
    choice._free_cores = lambda: 1          # a busy machine: no probe of all threads
    sets, seen = [], []
    real = numba.set_num_threads
    monkeypatch.setattr(numba, "set_num_threads", lambda n: (sets.append(n), real(n)))
    sim.run(50, triggers=[lambda s: seen.append(numba.get_num_threads())])
    assert sets == [1, 2] and set(seen) == {1} and numba.get_num_threads() == 2

    def fail(s):
        raise RuntimeError("a trigger failed")

    sets.clear()
    with pytest.raises(RuntimeError, match="a trigger failed"):
        sim.run(5, triggers=[fail])
    assert sets == [1, 2] and numba.get_num_threads() == 2


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_the_one_thread_way_sets_the_thread_count_for_the_step_and_restores_it():
    """Once per step, not per kernel; and back to all threads when a step raises."""
    from dembench.engine import ContactLaw, Scene, Simulation
    from dembench.packing import lattice_box

    numba.set_num_threads(2)
    particles, walls = lattice_box(K.ADAPTIVE_MIN_PARTICLES, 0.01, spacing=1.05, seed=0)
    sim = Simulation(Scene(particles, ContactLaw(1e7), walls, []), parallel=None)
    choice = sim.thread_choice
    choice.parallel = choice.running_parallel = False
    seen = []

    def count_threads(name):
        kernel = sim.kernels[name]

        def wrapper(*args):
            seen.append(numba.get_num_threads())
            return kernel(*args)
        return wrapper

    for name in K.STEP_KERNELS:
        sim.kernels[name] = count_threads(name)
    sim.advance()
    assert seen and set(seen) == {1} and numba.get_num_threads() == 2

    def fail(*args):
        raise RuntimeError("a kernel failed")

    sim.kernels["pair_forces"] = fail
    with pytest.raises(RuntimeError, match="a kernel failed"):
        sim.advance()
    assert numba.get_num_threads() == 2 and not choice._in_step


def test_one_thread_runs_the_parallel_variant_on_one_thread_and_restores_the_count():
    clock = Clock()
    calls = []
    before = numba.get_num_threads()
    f = _numba.OneThread(fake_kernel(clock, {1: 1.0, 2: 1.0}, calls))
    assert f(1) == ("parallel", 1, 1)
    assert calls == [("parallel", 1)]
    assert numba.get_num_threads() == before
    assert not _numba.runs_parallel(f)


@pytest.mark.parametrize("n, parallel", [(100, None), (100, False), (100, True), (5000, None),
                                         (5000, False), (5000, True)])
def test_step_kernels(n, parallel):
    kernels, choice = K.step_kernels(n, parallel)
    assert set(kernels) == set(K.STEP_KERNELS)
    assert (choice is not None) == (parallel is None and n >= K.ADAPTIVE_MIN_PARTICLES
                                    and numba.get_num_threads() > 1)
    f = kernels["pair_forces"]
    if parallel:
        assert f is K.pair_forces.parallel
    elif n < K.ADAPTIVE_MIN_PARTICLES:
        assert f is K.pair_forces.serial
    elif parallel is None and numba.get_num_threads() > 1:
        assert f.choice is choice and all(k.choice is choice for k in kernels.values())
    else:
        assert isinstance(f, _numba.OneThread)


def test_runs_parallel_answers_for_the_kernel_a_wrapper_names():
    def wrapped(kernel):
        def wrapper(*a):
            return kernel(*a)
        wrapper.__wrapped__ = kernel
        return wrapper

    assert _numba.runs_parallel(wrapped(K.pair_forces.parallel))
    assert not _numba.runs_parallel(wrapped(K.pair_forces.serial))
    assert not _numba.runs_parallel(wrapped(wrapped(_numba.OneThread(K.pair_forces))))
    choice = _numba.ThreadChoice()
    chosen = choice.kernel(K.pair_forces)
    for way in (True, False):
        choice.parallel = way
        assert _numba.runs_parallel(wrapped(chosen)) is way


def test_a_simulation_calls_its_kernels_through_one_mapping():
    assert set(K.simulation_kernels(100, False)[0]) == set(K.STEP_KERNELS) | set(
        K.NEIGHBOUR_KERNELS) | set(K.OTHER_STEP_KERNELS)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_switching_ways_at_any_step_gives_the_one_thread_trajectory():
    """A simulation whose thread choice changes at arbitrary steps (the neighbour scan
    with it) follows the one-thread simulation bit for bit."""
    from dembench.engine import ContactFriction, ContactLaw, Gravity, Scene, Simulation
    from dembench.packing import lattice_box

    numba.set_num_threads(2)

    def make(parallel):
        particles, walls = lattice_box(K.ADAPTIVE_MIN_PARTICLES, 0.01, spacing=1.05,
                                       size_spread=0.3, seed=0, speed=0.3)
        scene = Scene(particles, ContactLaw(1e7), walls, [Gravity(), ContactFriction(0.5)])
        return Simulation(scene, parallel=parallel)

    one, chosen = make(False), make(None)
    choice = chosen.thread_choice
    assert choice is not None
    # (the way chosen, the way run): the two differ while a probe runs
    ways = itertools.cycle([(True, True), (True, False), (False, False), (True, True),
                            (False, True), (False, False), (False, False)])
    used, run = set(), set()

    def set_way(sim):
        choice.parallel, choice.running_parallel = next(ways)
        used.add((choice.parallel, sim.neighbours.parallel))
        run.add((choice.parallel, choice.running_parallel))

    chosen.run(400, triggers=[set_way])
    one.run(400)
    assert used == run == {(True, True), (True, False), (False, True), (False, False)}
    assert chosen.neighbours.n_rebuilds == one.neighbours.n_rebuilds > 2
    for name in ("positions", "angles", "velocities", "spins"):
        assert np.array_equal(getattr(chosen.state, name), getattr(one.state, name)), name


@pytest.mark.parametrize("user", [{}, {"OMP_WAIT_POLICY": "ACTIVE", "GOMP_SPINCOUNT": "5"},
                                  {"OMP_WAIT_POLICY": "ACTIVE"}, {"GOMP_SPINCOUNT": "0"}])
def test_the_openmp_wait_settings_are_set_unless_the_user_set_them(user):
    import json
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT")}
    env.update(user)
    code = ("import json, os, dembench._numba; print(json.dumps({k: os.environ.get(k) for k in "
            "('OMP_WAIT_POLICY', 'GOMP_SPINCOUNT')}))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout
    expected = {"OMP_WAIT_POLICY": None, "GOMP_SPINCOUNT": None, **user} if user else {
        "OMP_WAIT_POLICY": "PASSIVE", "GOMP_SPINCOUNT": "1000"}
    assert json.loads(out) == expected
