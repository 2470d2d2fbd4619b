"""Stability cases over many steps: a 1e6-step undamped run, and a run made unstable on purpose."""

from __future__ import annotations

import os
import re
import tempfile

import numpy as np

from ..engine import ContactLaw, InstabilityError, LineWall, Particles, Scene, Simulation, Trigger
from ..io.checkpoint import read_checkpoint
from .harness import information, upper
from .observers import Monitor, nonfinite
from .runs import CLEAR_STOP, Case, run_case, window
from .scenes import ServoPacking, box_domain, energy_overlap_bound
from .standard import DENSITY, KN, SIZE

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
    mass = prep.bodies.mass
    vel = rng.normal(0.0, 1.0, (n, 2))
    vel -= np.average(vel, axis=0, weights=mass)
    vel *= np.sqrt(elastic / (0.5 * np.sum(mass * np.sum(vel ** 2, axis=1))))  # K0 = E0
    walls = [LineWall(prep.walls.point[k], prep.walls.normal[k], name=nm)
             for k, nm in enumerate(["bottom", "right", "top", "left"])]
    pos, ang = prep.state.positions.copy(), prep.state.angles.copy()
    index = prep.bodies.shape.copy()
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
                      f"z = {sim.coordination_number():.2f}, {sim.neighbours.n_rebuilds} "
                      f"rebuilds; bound 3 x {WALK_RATE:g} sqrt(steps) + {WALK_OFFSET:g}"),
                upper(name, "|drift over the run| / E0 (linear fit x steps)",
                      abs(slope) * steps, bound,
                      f"slope {slope * 1e6:+.3g} per 1e6 steps"),
                upper(name, "energy random-walk rate per sqrt(step) / E0", rate,
                      2.0 * WALK_RATE, f"over lags of {lag * every} steps"),
                upper(name, "|t| of the mean energy change over blocks (secular drift)",
                      abs(t), 4.0, f"{blocks.size} blocks of {lag * every} steps")]

    b = sim0.bodies
    return run_case(Case(name, make, steps, domain, lambda s: total, bound,
                         energy_overlap_bound(total, KN / float(b.size.max()) ** 2,
                                              b.area.min()),
                         overlap_note="c S^2/2 <= total energy", every=every,
                         energy_note="scale: initial kinetic + elastic; bound: the random walk",
                         det_steps=window(quick), extra=extra,
                         observers=[Trigger(every, record)]))


def _inspect_checkpoint(path, expected_step, crit):
    """(intact, note) of the checkpoint a stopped run left: loads, finite, at ``expected_step``."""
    if not os.path.exists(path):
        return False, "no checkpoint was written"
    try:
        meta, arrays = read_checkpoint(path)
        finite = all(np.all(np.isfinite(arrays[k])) for k in ("pos", "ang", "vel", "spin"))
        return (finite and meta["step"] == expected_step,
                f"checkpoint at step {meta['step']} (expected {expected_step}), "
                f"finite={finite}, stored dt = {meta['dt'] / crit:.3g} critical")
    except Exception as e:      # a corrupt file is the failure reported
        return False, f"{type(e).__name__}: {e}"


def guard_demo(quick=False):
    """A run made unstable on purpose stops with a clear error; its checkpoint resumes.

    A servo packing (k_n / sigma0 = 1e4) is brought to rest at the default step,
    then the time step is set to 3 x critical with ``set_time_step(dt,
    validate=False)`` and the run continues with a checkpoint every 5 steps.
    """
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
        m = re.match(CLEAR_STOP, msg)
        rows.append(upper(name, "stopped with InstabilityError naming step and particles "
                                "(0 = yes)", 0 if m else 1, 0, msg[:160] or "no error"))
        rows.append(upper(name, "non-finite state entries at the stop", nonfinite(sim), 0))
        if err is None:
            return rows
        stop = int(m.group(1))
        rows.append(information(name, "steps run at 3 x critical before the stop (information)",
                                stop - step0, f"checkpoint every {every} steps"))
        intact, note = _inspect_checkpoint(path, (stop - 1) // every * every, crit)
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
