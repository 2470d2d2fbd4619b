"""How a stability case is run and judged: the ``Case`` and ``run_case``.

Every case is a scene built by ``make(parallel)``, run for a fixed number of steps
and observed every ``every`` steps. Besides its own measures (``extra``), each case
checks that

* the run completes with no ``InstabilityError`` and a finite state (cases with
  ``allow_guard_stop`` admit a clean stop by the guard);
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
"""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import dataclass, field
from typing import Callable

import numba
import numpy as np

from ..engine import InstabilityError, Simulation, Trigger
from .harness import upper
from .observers import Monitor, mechanical, nonfinite, outside, state_vector


CLEAR_STOP = r"step (\d+): .*particles? \d+"
"""What an InstabilityError that names its step (the group) and particles starts with."""


def window(quick) -> int:
    """Length of the thread-comparison window, steps (2 threads are slow on a busy machine)."""
    return 100 if quick else 3000


@dataclass
class Case:
    """One stability run.

    make(parallel) returns (simulation, list of Trigger that drive it, e.g. servo
    targets); it must build the same scene every time. ``energy_scale(sim)``,
    evaluated at the end of the serial run, is the energy the balance error is
    measured against (J/m). ``overlap_bound`` is a number or ``f(sim)``.
    """

    name: str
    make: Callable
    steps: int
    domain: tuple
    energy_scale: Callable
    energy_bound: float
    overlap_bound: float | Callable
    overlap_note: str = ""
    energy_note: str = ""
    every: int = 1
    det_steps: int | None = None       # length of the thread-comparison window
    det_start: int | None = None       # its first step; default: the last det_steps steps
    allow_guard_stop: bool = False
    extra: Callable | None = None      # extra(sim, monitor) -> list of rows
    observers: list = field(default_factory=list)   # Triggers of the serial run only
    # on_resume(sim) after Simulation.from_checkpoint: re-applies what a checkpoint did
    # not keep (servo targets, before the fix of D4 in ec48987; now a no-op check)
    on_resume: Callable | None = None
    det_align: int = 1                 # the window starts on a multiple of this step
    results: dict = field(default_factory=dict)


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



def balance_row(name: str, monitor, scale: float, bound: float):
    """The row bounding the energy balance error of a run on both signs.

    A positive error is energy created; a negative one is losses booked that did
    not happen (over-counted friction or damping). Both count against ``bound``.
    """
    worst = max(monitor.max_balance, -monitor.min_balance)
    worst = worst / scale if np.isfinite(worst) else np.inf
    return upper(name, "energy balance error: max |balance_error| / scale", worst, bound,
                 f"min {monitor.min_balance / scale:.2g}, max {monitor.max_balance / scale:.2g}")


def run_case(case: Case) -> list:
    """Run ``case`` serially, judge it, and repeat its window with the parallel kernels."""
    rows = []
    sim, triggers = case.make(False)
    mon = Monitor()
    det_steps = case.steps if case.det_steps is None else min(case.det_steps, case.steps)
    start = case.steps - det_steps if case.det_start is None else case.det_start
    start -= start % case.det_align
    reference = {}
    tmp = tempfile.TemporaryDirectory()
    path = os.path.join(tmp.name, "window.npz")
    mech0 = mechanical(sim)
    gained = {"max": 0.0}

    def watch(s):
        mon(s)
        gained["max"] = max(gained["max"], mechanical(s) - mech0)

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
        sim.run(case.steps, triggers=list(triggers) + [Trigger(case.every, watch), Trigger(1, save)]
                + list(case.observers), progress=False)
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
    rows.append(balance_row(name, mon, scale, case.energy_bound))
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
    measure = "entries differing from serial (parallel, 1 and 2 threads)"
    if os.path.exists(path) and "state" in reference:
        diffs, note = compare_threads(path, window_steps, list(triggers), reference["state"],
                                      window_error, on_resume=case.on_resume, start=start)
        if window_error:
            note = f"from step {start} to the stop at step {sim.step}; " + note.split("; ", 1)[1]
        rows.append(upper(name, measure, diffs, 0, note))
    else:
        rows.append(upper(name, measure, np.inf, 0, "the run stopped before the comparison window"))
    tmp.cleanup()
    return rows
