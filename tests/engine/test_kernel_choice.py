"""How a simulation's step kernels run: one thread, all threads, or the faster of the two."""

import types

import numba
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


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_fastest_follows_the_faster_way_and_probes_the_other(monkeypatch):
    clock = Clock()
    monkeypatch.setattr(_numba.time, "perf_counter", clock)
    numba.set_num_threads(2)
    cost = {1: 1.0, 2: 3.0}                   # two threads collapsed, as under load
    calls = []
    f = _numba.Fastest(fake_kernel(clock, cost, calls))
    assert f(7) == ("parallel", 2, 7)
    for k in range(2 * f.PROBE):
        assert f(k)[2] == k                   # every call returns its own result
    assert not f.parallel                     # the probe found one thread faster
    assert numba.get_num_threads() == 2
    # 3 x slower: the next probe of two threads comes after twice the period
    n = len(calls)
    for k in range(2 * f.PERIOD + f.PROBE):
        f(k)
    probes = [t == 2 for _, t in calls[n:]]
    assert sum(probes) == f.PROBE and not any(probes[:f.PERIOD + f.PROBE])
    cost[2] = 0.5                             # the load went away
    for k in range(6 * f.PERIOD):
        f(k)
    assert f.parallel
    assert _numba.runs_parallel(f)
    assert all(name == "parallel" for name, _ in calls)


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
    kernels = K.step_kernels(n, parallel)
    assert set(kernels) == set(K.STEP_KERNELS)
    f = kernels["pair_forces"]
    if parallel:
        assert f is K.pair_forces.parallel
    elif n < K.ADAPTIVE_MIN_PARTICLES:
        assert f is K.pair_forces.serial
    elif parallel is None and numba.get_num_threads() > 1:
        assert isinstance(f, _numba.Fastest)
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
    fastest = _numba.Fastest(K.pair_forces)
    for choice in (True, False):
        fastest.parallel = choice
        assert _numba.runs_parallel(wrapped(fastest)) is choice


def test_a_simulation_calls_its_kernels_through_one_mapping():
    assert set(K.simulation_kernels(100, False)) == set(K.STEP_KERNELS) | set(
        K.NEIGHBOUR_KERNELS) | set(K.OTHER_STEP_KERNELS)
