#!/usr/bin/env python
"""Engine benchmark: dense pentagon packings stepped by dembench and, side by side, by pymunk.

    python benchmarks/engine.py                    # N = 4500 and 18000 (~6-10 min)
    python benchmarks/engine.py --quick            # N = 1000 and 4500, fewer repeats
    python benchmarks/engine.py --json out.json --markdown table.md

What is measured (all in one process unless said otherwise):

* packings: ``dembench.packing.compressed_box`` at 100 kPa (friction 0.3 during
  compression, affine pre-compression, then servo walls); generated once and cached
  as a ``Simulation`` checkpoint under ``--cache`` (default ``~/.cache/dembench``);
* step throughput (particle-steps/s, median of ``--repeats`` blocks, 1- and
  2-thread blocks interleaved) for several effect sets, starting from the cached
  packing with its tangential contact history; the packing walls are fixed;
* the cost of each kernel (by wrapping the kernels the step calls, ``Simulation.kernels``)
  and the Verlet-list rebuild frequency;
* memory: the nbytes of every numpy array the Simulation holds (``Simulation.arrays``),
  per particle, plus a tracemalloc and an RSS delta of building the simulation and its
  first steps;
* first-run numba compile time in a fresh subprocess with an empty
  ``NUMBA_CACHE_DIR``, and again with the cache it left;
* determinism: positions, angles and velocities after k steps with 1 and 2 threads;
* pymunk (Chipmunk2D, default 10 iterations) stepping the same packing (same
  vertices, fixed walls as static segments, friction 0.3, no gravity) in the same
  process; ``pymunk_ratio`` = dembench particle-steps/s / pymunk particle-steps/s.

The machine is shared: every rate is the median of several blocks, and the load
average before and after is recorded.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from dembench.presets import BIAXIAL_BEFORE_PRESETS  # noqa: E402

T0 = time.perf_counter()


def log(msg):
    print(f"[{time.perf_counter() - T0:7.1f} s] {msg}", file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- set-up

FRICTION = 0.3
PRESSURE = 1e5
KN = 1e8
SIZE = 1e-2


def generation_params(n):
    """compressed_box arguments.

    The largest wall speed grows like sqrt(N) (a constant strain rate, so the
    number of steps does not grow with the box); the servo gain is capped so that
    gain x wall contact stiffness x dt, which is independent of N, stays < 1.
    """
    return dict(size=SIZE, pressure=PRESSURE, normal_stiffness=KN, friction=FRICTION,
                size_spread=0.2, seed=0, tolerance=0.05, max_steps=80_000,
                wall_speed=round(2.5e-4 * float(np.sqrt(n / 1000.0)), 6),
                servo_speed=round(min(1e-3 * float(np.sqrt(n / 1000.0)), 2e-3), 6),
                kinetic_tolerance=1e-3,
                check_every=500, precompress=0.02, precompress_z=2.5, precompress_steps=300)


def effect_sets(walls_extent=None):
    """Label -> list of effects. ``friction`` is the headline case."""
    from dembench.engine import (ContactDamping, ContactFriction, Gravity, LocalDamping,
                                 WallServo)
    mu = ContactFriction(FRICTION)
    sets = {
        "contacts": [],
        "friction": [mu],
        "friction+Gravity((0,0))": [mu, Gravity((0.0, 0.0))],
        "friction+gravity": [mu, Gravity()],
        "friction+damping": [mu, ContactDamping(0.5)],
        "friction+local": [mu, LocalDamping(0.7)],
    }
    if walls_extent is not None:
        w, h, dt = walls_extent
        speed = 2e-4 * SIZE / dt
        sets["all"] = [mu, ContactDamping(0.5), LocalDamping(0.7), Gravity(),
                       WallServo("top", PRESSURE * w, speed / (PRESSURE * w), speed),
                       WallServo("right", PRESSURE * h, speed / (PRESSURE * h), speed)]
    return sets


def describe(effects):
    return [repr(e) for e in effects]


TILE_BASE = 1125
"""The packings of ``TILES`` are k x k copies of the compressed packing of this many."""
TILES = {4500: 2, 18000: 4}
RELAX = dict(check_every=500, max_steps=3000, tolerance=0.05, kinetic_tolerance=1e-2)
"""Servo relaxation of a tiled packing: until both wall stresses are within
``tolerance`` of the target and kinetic / elastic < ``kinetic_tolerance``."""


def _cache_key(*parts):
    from dembench import __version__
    return hashlib.sha1(json.dumps([__version__, *parts], sort_keys=True).encode()
                        ).hexdigest()[:10]


def packing(n, cache_dir: Path):
    """The compressed packing of n pentagons (a Simulation) and its info, cached.

    N in ``TILES`` is built from copies of the ``TILE_BASE`` packing (``tiled``);
    other N directly by ``compressed_box``.
    """
    from dembench.engine import Simulation
    if n in TILES:
        k = TILES[n]
        path = cache_dir / f"tiled_box-n{n}-{_cache_key(n, TILE_BASE, k, RELAX, generation_params(TILE_BASE))}.npz"
    else:
        path = cache_dir / f"compressed_box-n{n}-{_cache_key(n, generation_params(n))}.npz"
    meta_path = path.with_suffix(".json")
    if path.exists() and meta_path.exists():
        try:
            base = Simulation.from_checkpoint(path)
            info = json.loads(meta_path.read_text())
            info["cached"] = True
            log(f"packing N={n}: loaded {path}")
            return base, info
        except Exception as exc:       # a checkpoint of an older format: regenerate
            log(f"packing N={n}: cached checkpoint unusable ({exc!r}); regenerating")
    cache_dir.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    c = time.process_time()
    if n in TILES:
        tile, tile_info = packing(TILE_BASE, cache_dir)
        info = tiled(tile, TILES[n], path)
        info["tile"] = dict(tile_info, n_particles=TILE_BASE)
        # what a newcomer without the cache waits for: the tile, then the tiling
        info["generation_with_tile_seconds"] = (time.perf_counter() - t
                                                + (0.0 if tile_info.get("cached")
                                                   else tile_info["generation_seconds"]))
    else:
        info = compressed(n, path)
    info = dict(info, generation_seconds=time.perf_counter() - t,
                generation_cpu_seconds=time.process_time() - c)
    meta_path.write_text(json.dumps(info, indent=1))
    log(f"packing N={n}: z = {info['coordination_number']:.3f}, "
        f"{info['generation_seconds']:.0f} s")
    info["cached"] = False
    return Simulation.from_checkpoint(path), info


def _progress():
    last = [0.0]

    def progress(msg):
        if time.perf_counter() - last[0] > 15.0:
            last[0] = time.perf_counter()
            log("  " + msg)
    return progress


def compressed(n, path):
    """Generate the packing of n by ``compressed_box`` into the checkpoint ``path``."""
    from dembench.engine import InstabilityError
    from dembench.packing import compressed_box
    params = generation_params(n)
    log(f"packing N={n}: generating with compressed_box({n}, **{params})")
    for attempt in range(3):
        # an engine instability (a degenerate contact) depends on the arrangement:
        # another seed gives another packing of the same kind
        seeded = dict(params, seed=params["seed"] + attempt)
        try:
            _, _, info = compressed_box(n, checkpoint=path, log=_progress(), **seeded)
            break
        except InstabilityError as exc:
            log(f"packing N={n}, seed {seeded['seed']}: {exc}; retrying with another seed")
            failure = str(exc)
    else:
        raise RuntimeError(f"packing N={n}: compressed_box failed 3 times")
    return dict(info, recipe="compressed_box", params=seeded,
                failed_attempts=[failure] if attempt else [])


def tiled(tile, k, path):
    """k x k copies of the packing ``tile`` in one box, relaxed by servo walls; saved at ``path``.

    The copies touch where their walls were; the tangential springs of the
    contacts inside each copy are carried over. Then the top and right walls
    servo to ``PRESSURE`` with local damping (``RELAX``), as in ``compressed_box``.
    """
    from dembench.engine import (ContactFriction, ContactLaw, LineWall, LocalDamping,
                                 Particles, Scene, Simulation, WallServo)
    from dembench.engine import kernels as K
    n0 = tile.n
    x0, y0 = tile.walls.point[3, 0], tile.walls.point[0, 1]
    w, h = box_extent(tile)
    offsets = np.array([(a * w, b * h) for b in range(k) for a in range(k)])
    p0 = tile.scene.particles
    particles = Particles(p0.shapes, np.tile(tile.bodies.shape, k * k),
                          (tile.state.positions[None] + offsets[:, None]).reshape(-1, 2),
                          np.tile(tile.state.angles, k * k), density=np.tile(p0.density, k * k))
    n = particles.n
    walls = [LineWall((0.0, y0), (0.0, 1.0), name="bottom"),
             LineWall((x0 + k * w, 0.0), (-1.0, 0.0), name="right"),
             LineWall((0.0, y0 + k * h), (0.0, -1.0), name="top"),
             LineWall((x0, 0.0), (1.0, 0.0), name="left")]
    W, H = k * w, k * h
    probe_dt = tile.dt
    speed = generation_params(n)["servo_speed"] * SIZE / probe_dt
    effects = [ContactFriction(FRICTION), LocalDamping(0.7),
               WallServo("top", PRESSURE * W, speed / (PRESSURE * W), speed),
               WallServo("right", PRESSURE * H, speed / (PRESSURE * H), speed)]
    sim = Simulation(Scene(particles, ContactLaw(tile.kn), walls, effects))
    # pair keys i * n + j of each copy, in order (copies are numbered like their keys)
    i0, j0 = tile.neighbours.pairs[:, 0], tile.neighbours.pairs[:, 1]
    keys = np.concatenate([(i0 + t * n0) * n + j0 + t * n0 for t in range(k * k)])
    K.carry_history.serial(keys, np.tile(tile.neighbours.history, k * k), sim.neighbours.keys,
                           sim.neighbours.history)
    sim.evaluate_forces()
    log(f"packing N={n}: {k} x {k} copies of the N={n0} packing, relaxing ({RELAX})")
    steps, converged, progress = 0, False, _progress()
    while steps < RELAX["max_steps"]:
        sim.run(RELAX["check_every"], progress=False)
        steps += RELAX["check_every"]
        W, H = box_extent(sim)
        sim.set_servo_target("top", PRESSURE * W)
        sim.set_servo_target("right", PRESSURE * H)
        sy, sx = sim.wall_force("top")[1] / W, sim.wall_force("right")[0] / H
        e = sim.energy()
        ratio = e["kinetic"] / max(e["elastic"], 1e-300)
        progress(f"step {steps}: stress xx, yy / p = {sx / PRESSURE:.4f}, {sy / PRESSURE:.4f}, "
                 f"kinetic/elastic = {ratio:.3g}, z = {sim.coordination_number():.3f}")
        if (abs(sx / PRESSURE - 1.0) < RELAX["tolerance"]
                and abs(sy / PRESSURE - 1.0) < RELAX["tolerance"]
                and ratio < RELAX["kinetic_tolerance"]):
            converged = True
            break
    sim.save_checkpoint(path)
    return dict(recipe=f"{k} x {k} copies of the N = {n0} packing", steps=steps,
                precompress_stages=0, coordination_number=sim.coordination_number(),
                stress_xx=float(sx), stress_yy=float(sy), kinetic_over_elastic=float(ratio),
                converged=converged, relax=RELAX)


def shipped_specimen():
    from dembench.specimen import Specimen
    return Specimen.load(ROOT / "data" / "specimen_1500_delta0.nc")


BIAXIAL_TILES = {1500: (1, 1), 6000: (2, 2), 18000: (3, 4)}
"""Biaxial scenes: the shipped specimen and copies of it side by side (across, up)."""


def biaxial_specimen(n):
    """The shipped 1500-pentagon specimen, or (across x up) copies of it in one box.

    The copies touch where their walls were; the membrane and the platens of
    ``BiaxialTest`` then hold the whole, as they hold the shipped specimen.
    """
    from dembench.specimen import Specimen
    sp = shipped_specimen()
    nx, ny = BIAXIAL_TILES[n]
    if (nx, ny) == (1, 1):
        return sp
    x0, y0, x1, y1 = sp.box
    w, h = x1 - x0, y1 - y0
    offsets = np.array([(a * w, b * h) for b in range(ny) for a in range(nx)])
    m = nx * ny
    return Specimen(sp.shapes, np.tile(sp.shape_index, m),
                    (sp.positions[None] + offsets[:, None]).reshape(-1, 2),
                    np.tile(sp.angles, m), np.tile(sp.density, m),
                    np.array([x0, y0, x0 + nx * w, y0 + ny * h]),
                    dict(sp.attrs, tiled=f"{nx} x {ny} copies"))


MODES = {"serial": False, "parallel": True, "default": None}
"""Kernel choice of a case -> ``Simulation(parallel=...)``; "default" is what users get."""


def make_sim(base, effects, mode="default"):
    """A simulation of the packing ``base`` (a Simulation) with fixed walls and ``effects``.

    The particles start at rest; when friction is named, the tangential history of
    the compression (elongation of every contact spring) is carried over.
    """
    from dembench.engine import ContactLaw, LineWall, Particles, Scene, Simulation
    from dembench.engine import kernels as K
    from dembench.engine import ContactFriction
    p0 = base.scene.particles
    particles = Particles(p0.shapes, base.bodies.shape, base.state.positions, base.state.angles,
                          density=p0.density)
    walls = [LineWall(base.walls.point[k], base.walls.normal[k], name=base.walls.names[k])
             for k in range(len(base.walls))]
    sim = Simulation(Scene(particles, ContactLaw(base.kn), walls, list(effects)),
                     parallel=MODES[mode])
    if any(isinstance(e, ContactFriction) for e in effects):
        old, new = base.neighbours, sim.neighbours
        K.carry_history.serial(old.keys, old.history, new.keys, new.history)
        K.carry_history.serial(old.wall_keys, old.wall_history, new.wall_keys, new.wall_history)
        sim.evaluate_forces()
        sim.initial_energy = sim.mechanical_energy()
    return sim


BIAXIAL_SETTINGS = BIAXIAL_BEFORE_PRESETS
"""``BiaxialTest``'s defaults when BENCHMARKS.md's biaxial rates were measured: kept, so that
rates and rebuilds stay comparable."""


def make_biaxial(n, mode="default"):
    """``BiaxialTest`` (membrane, platens) on ``biaxial_specimen(n)`` at ``BIAXIAL_SETTINGS``."""
    from dembench.loading import BiaxialTest
    return BiaxialTest(biaxial_specimen(n), parallel=MODES[mode], **BIAXIAL_SETTINGS)


def box_extent(sim):
    p = sim.walls.point
    return float(p[1, 0] - p[3, 0]), float(p[2, 1] - p[0, 1])


# --------------------------------------------------------------------------- timing

def set_threads(t):
    import numba
    numba.set_num_threads(int(t))


def _sim_of(case):
    return getattr(case, "sim", case)


def time_blocks(cases, steps, repeats, warmup=20):
    """Rates of each case ((threads, mode) -> Simulation or BiaxialTest); blocks alternate.

    Returns per key the median, min, max and samples of particle-steps per
    wall-second, the median per CPU-second of this process (all its threads),
    and the rebuild rate.
    """
    for (t, _), case in cases.items():
        set_threads(t)
        case.run(warmup, progress=False)
    wall = {k: [] for k in cases}
    cpu = {k: [] for k in cases}
    rebuilds = {k: 0 for k in cases}
    for _ in range(repeats):
        for key, case in cases.items():
            sim = _sim_of(case)
            set_threads(key[0])
            r0 = sim.neighbours.n_rebuilds
            t0, c0 = time.perf_counter(), time.process_time()
            case.run(steps, progress=False)
            el, ec = time.perf_counter() - t0, time.process_time() - c0
            wall[key].append(sim.n * steps / el)
            cpu[key].append(sim.n * steps / max(ec, 1e-9))
            rebuilds[key] += sim.neighbours.n_rebuilds - r0
    set_threads(max(k[0] for k in cases))
    return {k: dict(median=float(np.median(wall[k])), min=float(np.min(wall[k])),
                    max=float(np.max(wall[k])), samples=[float(x) for x in wall[k]],
                    per_cpu_s=float(np.median(cpu[k])),
                    rebuilds_per_1000_steps=1000.0 * rebuilds[k] / (steps * repeats))
            for k in cases}


PAIRS = 40
"""Short paired blocks of the default and the serial case under load (20 with --quick)."""
PAIR_BUDGET = 3.75e5
"""Particle-steps per paired block (250 steps at N = 1500, 21 at 18000)."""


def paired_blocks(cases, pairs):
    """Default (2 threads) / serial rates of ``pairs`` pairs of short blocks (``PAIR_BUDGET``
    particle-steps, at least 5 steps), run one after the other, the order swapped every
    pair: a drift of the machine's speed, which moves the long blocks of ``time_blocks``
    apart by several per cent, changes a pair little. Returns the record's entries
    ``paired_ratios`` and ``paired_steps_per_block`` (empty without both cases)."""
    keys = [(1, "serial"), (2, "default")]
    if not all(k in cases for k in keys):
        return {}
    steps = max(5, int(PAIR_BUDGET / _sim_of(cases[keys[0]]).n))
    out = []
    for i in range(pairs):
        rate = {}
        for key in keys if i % 2 == 0 else keys[::-1]:
            case = cases[key]
            set_threads(key[0])
            t0 = time.perf_counter()
            case.run(steps, progress=False)
            rate[key] = _sim_of(case).n * steps / (time.perf_counter() - t0)
        out.append(rate[keys[1]] / rate[keys[0]])
    set_threads(max(k[0] for k in cases))
    return dict(paired_ratios=out, paired_steps_per_block=steps)


def case_keys(threads, parallel_on_1=False):
    """(threads, mode) of a case: the serial kernels on 1 thread (what NUMBA_NUM_THREADS=1
    gives), the parallel ones and the default choice on more; ``parallel_on_1`` adds the
    parallel kernels on 1 thread."""
    keys = [(1, "serial")] if 1 in threads else []
    if parallel_on_1 and 1 in threads:
        keys.append((1, "parallel"))
    for t in threads:
        if t > 1:
            keys += [(t, "parallel"), (t, "default")]
    return keys


def case_sims(base, effects, threads, parallel_on_1=False):
    out = {}
    for t, mode in case_keys(threads, parallel_on_1):
        set_threads(t)
        out[(t, mode)] = make_sim(base, effects, mode)
    set_threads(max(threads))
    return out


def biaxial_cases(n, threads):
    out = {}
    for t, mode in case_keys(threads):
        set_threads(t)
        out[(t, mode)] = make_biaxial(n, mode)
    set_threads(max(threads))
    return out


def variant_of(case, mode):
    """The kernel variant a case ran at its end: serial, parallel, or default -> either."""
    from dembench._numba import runs_parallel
    v = "parallel" if runs_parallel(_sim_of(case).kernels["pair_forces"]) else "serial"
    return f"default -> {v}" if mode == "default" else v


@contextlib.contextmanager
def spinner(active=True):
    """A second process spinning on one core while the block runs (started and stopped here)."""
    if not active:
        yield None
        return
    proc = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)
        yield proc.pid
    finally:
        proc.kill()
        proc.wait()


KERNEL_ORDER = ("kick_drift", "pair_forces", "wall_forces", "gather_kick", "carry_history",
                "world_geometry", "reduce_wall_loads", "verlet_pairs", "particle_pair_csr",
                "wall_candidates", "membrane_loads", "membrane_chain")
"""The profile's rows, in this order (then any other entry of ``Simulation.kernels``)."""


@contextlib.contextmanager
def kernel_timers(sim):
    """Time every kernel call of ``sim``: the entries of ``Simulation.kernels`` (every kernel
    its step calls) wrapped in place, restored on exit; yields {name: seconds}."""
    acc = {}
    saved = dict(sim.kernels)

    def wrap(f, name):
        acc.setdefault(name, 0.0)

        def wrapper(*a, **kw):
            t = time.perf_counter()
            try:
                return f(*a, **kw)
            finally:
                acc[name] += time.perf_counter() - t
        wrapper.__wrapped__ = f          # runs_parallel answers for the kernel
        return wrapper

    names = [k for k in KERNEL_ORDER if k in saved] + [k for k in saved if k not in KERNEL_ORDER]
    for name in names:
        sim.kernels[name] = wrap(saved[name], name)
    try:
        yield acc
    finally:
        sim.kernels.update(saved)


def profile(sims, steps):
    """Per-step milliseconds of each kernel and of the rest (Python, numpy), per thread count."""
    out = {}
    for (t, mode), sim in sims.items():
        set_threads(t)
        sim.run(5, progress=False)
        r0 = sim.neighbours.n_rebuilds
        with kernel_timers(sim) as acc:
            t0 = time.perf_counter()
            sim.run(steps, progress=False)
            total = time.perf_counter() - t0
        ms = {k: 1e3 * v / steps for k, v in acc.items() if v > 0.0}
        ms["rest (python, numpy)"] = 1e3 * total / steps - sum(ms.values())
        out[(t, mode)] = dict(total_ms=1e3 * total / steps, kernels_ms=ms,
                              rebuilds=sim.neighbours.n_rebuilds - r0, steps=steps, threads=t,
                              variant=variant_of(sim, mode))
    set_threads(max(k[0] for k in sims))
    return out


# --------------------------------------------------------------------------- memory

INVENTORY_GROUPS = {"particles": "per-particle state and world geometry",
                    "pairs": "pair lists (pairs, keys, history, coefficient, csr)",
                    "pair_contacts": "pair force buffers",
                    "walls": "wall contacts and walls",
                    "effects": "effects (friction force and work, boundary loads)",
                    "other": "other (shape table copies)",
                    "scene": "input Particles held by sim.scene"}
"""The memory table's group of each part of ``Simulation.arrays()``."""


def array_inventory(sim):
    """{group: bytes} of the numpy arrays the Simulation holds, each buffer once
    (``Simulation.nbytes_by_part``)."""
    return {INVENTORY_GROUPS.get(k, k): v for k, v in sim.nbytes_by_part().items()}


def memory(base, effects):
    """nbytes inventory, and the tracemalloc delta of building a simulation and 10 steps.

    numpy reports its buffers to tracemalloc; arrays numba allocates inside a kernel
    (the Verlet and csr lists) are not traced, the nbytes inventory counts them.
    """
    import gc
    import tracemalloc
    gc.collect()
    tracemalloc.start()
    c0 = tracemalloc.get_traced_memory()[0]
    sim = make_sim(base, effects)
    sim.run(10, progress=False)
    gc.collect()
    c1, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    inv = array_inventory(sim)
    n = sim.n
    return sim, dict(n_particles=n, arrays_bytes_per_particle=sum(inv.values()) / n,
                     groups_bytes_per_particle={k: v / n for k, v in sorted(inv.items())},
                     n_pairs=len(sim.neighbours.pairs),
                     pair_capacity=sim.neighbours.contacts.capacity,
                     tracemalloc_bytes_per_particle=(c1 - c0) / n,
                     tracemalloc_peak_bytes_per_particle=(peak - c0) / n)


# --------------------------------------------------------------------------- threading variants

VARIANT_N = 4500
"""N of the threading-setting variants (subprocesses)."""


def env_variants():
    """Other threading settings for the headline case, as environment variables.

    ``dembench._numba`` sets OMP_WAIT_POLICY=PASSIVE and GOMP_SPINCOUNT=1000 unless
    either is set. GOMP_SPINCOUNT=0 gives PASSIVE alone (sleep at once: the default
    before 2026-12-24); empty values give libgomp's own default (300,000 spins, then
    sleep; it warns on stderr).
    """
    out = {"PASSIVE without spinning": dict(OMP_WAIT_POLICY="PASSIVE", GOMP_SPINCOUNT="0"),
           "libgomp's default wait policy": dict(OMP_WAIT_POLICY="", GOMP_SPINCOUNT=""),
           "NUMBA_THREADING_LAYER=workqueue": dict(NUMBA_THREADING_LAYER="workqueue")}
    with contextlib.suppress(ImportError):
        import tbb  # noqa: F401
        out["NUMBA_THREADING_LAYER=tbb"] = dict(NUMBA_THREADING_LAYER="tbb")
    return out


def case_probe(n, label, steps, repeats, cache, loaded):
    """Run in a subprocess: time one case of the cached packing (every mode)."""
    import numba
    base, _ = packing(n, Path(cache))
    sims = case_sims(base, effect_sets((*box_extent(base), base.dt))[label], (1, 2))
    with spinner(loaded):
        res = time_blocks(sims, steps, repeats)
    out = {f"{t} {mode}": dict(r, variant=variant_of(sims[(t, mode)], mode))
           for (t, mode), r in res.items()}
    out["threading_layer"] = numba.threading_layer()
    print(json.dumps(out))


def measure_env_variant(env, n, label, steps, repeats, cache, loaded):
    r = subprocess.run([sys.executable, __file__, "--case-probe", str(n), label, str(steps),
                        str(repeats), str(int(loaded)), "--cache", str(cache)],
                       env=dict(os.environ, **env), capture_output=True, text=True, cwd=ROOT)
    if r.returncode != 0:
        raise RuntimeError(f"case probe ({env}) failed:\n{r.stderr}")
    return json.loads(r.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------- compile time

def compile_probe():
    """Run in a subprocess: import, then the first simulation of each effect set.

    The headline set ('friction') is built with the parallel kernels (as a large
    scene gets them) and then with the serial ones; the other sets with the
    parallel ones, as the benchmark uses them.
    """
    t0 = time.perf_counter()
    import numba  # noqa: F401
    from dembench.engine import ContactLaw, Scene, Simulation
    from dembench.packing import lattice_box
    t_import = time.perf_counter() - t0
    particles, walls = lattice_box(64, SIZE, spacing=0.99, size_spread=0.2, speed=0.05)
    out = dict(import_s=t_import, sets={})
    t = time.perf_counter()
    probe = Simulation(Scene(particles, ContactLaw(KN), walls, []))
    w, h = box_extent(probe)
    dt = probe.dt
    del probe
    probe_s = time.perf_counter() - t
    sets = effect_sets((w, h, dt))
    order = [("friction", True), ("friction", False)]
    order += [(k, True) for k in sets if k != "friction"]
    for label, par in order:
        t = time.perf_counter()
        sim = Simulation(Scene(particles, ContactLaw(KN), walls, sets[label]), parallel=par)
        sim.run(3, progress=False)
        out["sets"][f"{label} ({'parallel' if par else 'serial'})"] = time.perf_counter() - t
    # the set-up probe (no effects, serial kernels for 64 particles) compiles too
    out["sets"]["contacts (serial; the set-up probe)"] = probe_s
    out["total_s"] = time.perf_counter() - t0
    print(json.dumps(out))


def measure_compile():
    """Cold (empty NUMBA_CACHE_DIR) and warm (the cache the cold run left) subprocesses."""
    res = {}
    with tempfile.TemporaryDirectory(prefix="dembench-numba-cache-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("cold", "warm"):
            t = time.perf_counter()
            r = subprocess.run([sys.executable, __file__, "--compile-probe"], env=env,
                               capture_output=True, text=True, cwd=ROOT)
            wall = time.perf_counter() - t
            if r.returncode != 0:
                raise RuntimeError(f"compile probe failed:\n{r.stderr}")
            d = json.loads(r.stdout.strip().splitlines()[-1])
            d["process_wall_s"] = wall
            res[label] = d
            log(f"compile ({label} cache): process {wall:.1f} s, first set "
                f"'{next(iter(d['sets']))}' {next(iter(d['sets'].values())):.1f} s, "
                f"all {len(d['sets'])} sets {sum(d['sets'].values()):.1f} s")
    return res


# --------------------------------------------------------------------------- determinism

def determinism(base, effects, steps):
    """State after ``steps`` steps: serial variant (1 thread), parallel with 1 and 2 threads."""
    res = {}
    for label, t, mode in (("serial, 1 thread", 1, "serial"),
                           ("parallel, 1 thread", 1, "parallel"),
                           ("parallel, 2 threads", 2, "parallel")):
        set_threads(t)
        sim = make_sim(base, effects, mode)
        sim.run(steps, progress=False)
        st = sim.state
        res[label] = (st.positions.copy(), st.angles.copy(), st.velocities.copy(),
                      st.spins.copy(), sim.neighbours.n_rebuilds)
    set_threads(2)
    ref = res["parallel, 2 threads"]
    comparisons = {}
    for label, a in res.items():
        if label == "parallel, 2 threads":
            continue
        comparisons[label + " vs parallel, 2 threads"] = dict(
            identical=bool(all(np.array_equal(x, y) for x, y in zip(a[:4], ref[:4]))),
            max_abs_position_difference=float(np.max(np.abs(a[0] - ref[0]))))
    moved = float(np.max(np.hypot(*(ref[0] - base.state.positions).T)))
    return dict(steps=steps, identical=all(c["identical"] for c in comparisons.values()),
                comparisons=comparisons,
                max_abs_position_difference=max(c["max_abs_position_difference"]
                                                for c in comparisons.values()),
                rebuilds=[int(r[4]) for r in res.values()], max_displacement_m=moved)


# --------------------------------------------------------------------------- pymunk

def pymunk_space(base, threaded=False, scale=1000.0):
    """The packing as a pymunk Space, lengths in mm (Chipmunk's defaults suit ~1-100 units).

    Chipmunk multiplies the friction of the two shapes, so each shape gets sqrt(0.3).
    Walls are static segments whose surface lies on the wall lines.
    """
    import pymunk
    space = pymunk.Space(threaded=threaded)
    if threaded:
        space.threads = 2
    space.gravity = (0.0, 0.0)
    shapes = base.scene.particles.shapes
    mu = float(np.sqrt(FRICTION))
    density = float(base.scene.particles.density[0]) / scale ** 2
    items = []
    for i in range(base.n):
        s = int(base.bodies.shape[i])
        verts = [tuple(v) for v in shapes.local_vertices[s, : shapes.n_vertices[s]] * scale]
        body = pymunk.Body()
        body.position = tuple(base.state.positions[i] * scale)
        body.angle = float(base.state.angles[i])
        poly = pymunk.Poly(body, verts, radius=0.0)
        poly.density = density
        poly.friction = mu
        poly.elasticity = 0.0
        items += [body, poly]
    lo = base.walls.point.min(axis=0) * scale
    hi = base.walls.point.max(axis=0) * scale
    span = 2.0 * float(np.max(hi - lo))
    r = 0.5 * SIZE * scale
    for k in range(len(base.walls)):
        nrm = base.walls.normal[k]
        d = np.array([-nrm[1], nrm[0]])
        c = base.walls.point[k] * scale
        # a point on the wall line near the box: project the box centre on it
        mid = 0.5 * (lo + hi)
        c = mid + (nrm @ (c - mid)) * nrm - r * nrm
        seg = pymunk.Segment(space.static_body, tuple(c - span * d), tuple(c + span * d), r)
        seg.friction = mu
        seg.elasticity = 0.0
        items.append(seg)
    space.add(*items)
    return space


def time_pymunk(base, dt, steps, repeats, threaded=False):
    space = pymunk_space(base, threaded)
    t = time.perf_counter()
    for _ in range(3):
        space.step(dt)
    first = time.perf_counter() - t
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            space.step(dt)
        samples.append(base.n * steps / (time.perf_counter() - t0))
    contacts = None
    with contextlib.suppress(Exception):
        count = [0]

        def visit(arbiter):
            a, b = arbiter.shapes
            if a.body.body_type == b.body.body_type == a.body.DYNAMIC:
                count[0] += 1
        for body in space.bodies:
            body.each_arbiter(visit)
        contacts = count[0] / base.n       # each pair is visited from both bodies
    return dict(median=float(np.median(samples)), min=float(np.min(samples)),
                max=float(np.max(samples)), samples=[float(s) for s in samples],
                warmup_3_steps_s=first, coordination_number=contacts)


# --------------------------------------------------------------------------- report

def fmt_rate(x):
    return f"{x / 1e6:.3f}"


def markdown(records, meta):
    lines = []
    m = meta
    lines.append(f"Machine: {m['cpu']} ({m['cores']} cores), Python {m['python']}, numpy "
                 f"{m['numpy']}, numba {m['numba']} ({m['threading_layer']} threading layer; "
                 + ", ".join(f"{k}={v}" for k, v in m.get("threading_env", {}).items()
                             if v is not None) + "), "
                 f"pymunk {m['pymunk']}; load average {m['loadavg_start']} at the start and "
                 f"{m['loadavg_end']} at the end (shared machine). Command: `{m['command']}`, "
                 f"{m['wall_s'] / 60:.1f} min.")
    lines.append("")
    lines.append("Step throughput in M particle-steps/s: median of the timed blocks per "
                 "wall-second, (min-max) in brackets, and the median per CPU-second of the "
                 "process (all its threads). 'loaded': a second process spins on one core "
                 "(started by the benchmark). Kernels 'default -> x': the default "
                 "(`parallel=None`) ran x at the end of the case. `pymunk x` = dembench "
                 "median / pymunk median at the same N.")
    lines.append("")
    lines.append("| scene | N | effects | load | threads (kernels) | M particle-steps/s "
                 "| M per CPU-s | ms/step | rebuilds/1000 steps | bytes/particle | pymunk x |")
    lines.append("|---|---:|---|---|---|---:|---:|---:|---:|---:|---:|")
    for r in records:
        if r["kind"] != "step":
            continue
        ratio = "" if r["pymunk_ratio"] is None else f"{r['pymunk_ratio']:.1f}"
        bpp = "" if r["bytes_per_particle"] is None else round(r["bytes_per_particle"])
        lines.append(f"| {r['scene']} | {r['n_particles']} | {r['effect_set']} | {r['load']} | "
                     f"{r['threads']} ({r['variant']}) | "
                     f"{fmt_rate(r['particle_steps_per_s'])} ({fmt_rate(r['min'])}-"
                     f"{fmt_rate(r['max'])}) | {fmt_rate(r['particle_steps_per_cpu_s'])} | "
                     f"{r['ms_per_step']:.2f} | {r['rebuilds_per_1000_steps']:.1f} | {bpp} | "
                     f"{ratio} |")
    for r in records:
        if r["kind"] == "pymunk":
            z = "" if r["coordination_number"] is None else f", z = {r['coordination_number']:.2f}"
            lines.append(f"| pymunk | {r['n_particles']} | {r['variant']}{z} | quiet | "
                         f"{r['threads']} | {fmt_rate(r['particle_steps_per_s'])} "
                         f"({fmt_rate(r['min'])}-{fmt_rate(r['max'])}) | | "
                         f"{1e3 * r['n_particles'] / r['particle_steps_per_s']:.2f} | | | |")
    lines.append("")
    pk = [r for r in records if r["kind"] == "packing"]
    if pk:
        lines.append("| packing N | recipe | z (particle contacts/particle) | pairs in list | "
                     "generation (wall, CPU) | servo steps | stress xx, yy / p |")
        lines.append("|---:|---|---:|---:|---|---:|---|")
        for r in pk:
            gen = (f"{r['generation_seconds']:.0f} s, {r.get('generation_cpu_seconds', 0):.0f} s"
                   + (" (cached)" if r["cached"] else ""))
            if "generation_with_tile_seconds" in r:
                gen += f"; {r['generation_with_tile_seconds']:.0f} s with the tile"
            lines.append(f"| {r['n_particles']} | {r.get('recipe', 'compressed_box')} | "
                         f"{r['coordination_number']:.2f} | "
                         f"{r['n_pairs']} | {gen} | {r['steps']} + {r['precompress_stages']} "
                         f"affine stages | {r['stress_xx'] / PRESSURE:.3f}, "
                         f"{r['stress_yy'] / PRESSURE:.3f} |")
        lines.append("")
    for r in records:
        if r["kind"] == "memory":
            lines.append(f"Memory, N = {r['n_particles']} ({r['n_pairs']} candidate pairs, "
                         f"buffer capacity {r['pair_capacity']}): numpy arrays held by the "
                         f"Simulation {r['bytes_per_particle']:.0f} B/particle; tracemalloc "
                         f"after build + 10 steps {r['tracemalloc_bytes_per_particle']:.0f} "
                         f"B/particle (peak {r['tracemalloc_peak_bytes_per_particle']:.0f}).")
            lines.append("")
            lines.append("| arrays | bytes/particle |")
            lines.append("|---|---:|")
            for k, v in r["groups_bytes_per_particle"].items():
                lines.append(f"| {k} | {v:.0f} |")
            lines.append("")
    for r in records:
        if r["kind"] == "compile":
            c, w = r["cold"], r["warm"]
            first = next(iter(c["sets"]))
            lines.append(f"Compile (fresh subprocess, NUMBA_CACHE_DIR empty): import "
                         f"{c['import_s']:.1f} s, first simulation ('{first}') "
                         f"{c['sets'][first]:.1f} s, all {len(c['sets'])} effect sets "
                         f"{sum(c['sets'].values()):.1f} s, process {c['process_wall_s']:.1f} s. "
                         f"With the cache: import {w['import_s']:.1f} s, first simulation "
                         f"{w['sets'][first]:.2f} s, all sets {sum(w['sets'].values()):.1f} s, "
                         f"process {w['process_wall_s']:.1f} s.")
            lines.append("")
    for r in records:
        if r["kind"] == "determinism":
            comp = "; ".join(f"{k}: {'bitwise identical' if v['identical'] else 'DIFFERENT'}"
                             + ("" if v["identical"]
                                else f" (max |dx| {v['max_abs_position_difference']:.1e} m)")
                             for k, v in r["comparisons"].items())
            lines.append(f"- Determinism, N = {r['n_particles']}, effects '{r['effect_set']}', "
                         f"{r['steps']} steps from the packing (max displacement "
                         f"{r['max_displacement_m']:.2e} m, rebuilds {r['rebuilds']}): "
                         f"positions, angles, velocities, spins: {comp}.")
    lines.append("")
    for r in records:
        if r["kind"] == "profile":
            lines.append(f"Kernel profile, N = {r['n_particles']}, '{r['effect_set']}', "
                         f"{r['threads']} thread(s) ({r['variant']} kernels), {r['steps']} steps, {r['rebuilds']} rebuilds: "
                         f"{r['total_ms']:.2f} ms/step")
            lines.append("")
            lines.append("| part | ms/step | share |")
            lines.append("|---|---:|---:|")
            for k, v in sorted(r["kernels_ms"].items(), key=lambda kv: -kv[1]):
                lines.append(f"| {k} | {v:.3f} | {100 * v / r['total_ms']:.0f} % |")
            lines.append("")
    return "\n".join(lines)


# --------------------------------------------------------------------------- main

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="packings N = 1500 and 4500, biaxial N = 1500, 3 repeats")
    ap.add_argument("--json", metavar="PATH", help="write one record per case (a JSON list)")
    ap.add_argument("--markdown", metavar="PATH", help="write the tables as markdown")
    ap.add_argument("--cache", metavar="DIR", default=str(Path.home() / ".cache" / "dembench"),
                    help="where generated packings are kept (default ~/.cache/dembench)")
    ap.add_argument("--sizes", type=int, nargs="+",
                    help="packing sizes (default 1500 4500 18000)")
    ap.add_argument("--biaxial-sizes", type=int, nargs="*", choices=sorted(BIAXIAL_TILES),
                    help="biaxial scene sizes (default 1500 6000 18000)")
    ap.add_argument("--sets", nargs="+", metavar="LABEL",
                    help="effect sets of the packings (default: contacts and friction, every "
                         "set at the largest N; loaded: friction)")
    ap.add_argument("--no-loaded", action="store_true",
                    help="skip the cases with a spinning second process")
    ap.add_argument("--repeats", type=int, help="timed blocks per case (default 5, quick 3)")
    ap.add_argument("--no-pymunk", action="store_true")
    ap.add_argument("--no-compile", action="store_true", help="skip the compile subprocesses")
    ap.add_argument("--no-variants", action="store_true",
                    help="skip the headline case under other threading settings (subprocesses)")
    ap.add_argument("--compile-probe", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--case-probe", nargs=5,
                    metavar=("N", "LABEL", "STEPS", "REPEATS", "LOADED"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.compile_probe:
        compile_probe()
        return 0
    if args.case_probe:
        n, label, steps, repeats, loaded = args.case_probe
        case_probe(int(n), label, int(steps), int(repeats), args.cache, bool(int(loaded)))
        return 0

    import numba
    import dembench
    import dembench._numba  # noqa: F401  (sets the OpenMP environment the meta record reports)
    sizes = sorted(args.sizes or ([1500, 4500] if args.quick else [1500, 4500, 18000]))
    biaxial_sizes = sorted(([1500] if args.quick else [1500, 6000, 18000])
                           if args.biaxial_sizes is None else args.biaxial_sizes)
    repeats = args.repeats or (3 if args.quick else 5)
    n_pairs = PAIRS // 2 if args.quick else PAIRS
    budget = 1.0e6 if args.quick else 2.0e6        # particle-steps per timed block
    threads = (1, 2)
    big = max(sizes)
    cpu = "unknown"
    with contextlib.suppress(OSError):
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    try:
        import pymunk
        pymunk_version = pymunk.version
    except ImportError:
        pymunk_version = None
        args.no_pymunk = True
    empty = dict(n_particles=None, threads=None, effects=None, particle_steps_per_s=None,
                 bytes_per_particle=None, pymunk_ratio=None)
    meta = dict(empty, kind="meta", cpu=cpu, cores=os.cpu_count(),
                python=platform.python_version(), numpy=np.__version__,
                numba=numba.__version__, pymunk=pymunk_version, dembench=dembench.__version__,
                numba_num_threads=numba.config.NUMBA_NUM_THREADS, threading_layer="unknown",
                threading_env={k: os.environ.get(k) for k in (
                    "OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "NUMBA_THREADING_LAYER")},
                loadavg_start=[round(x, 2) for x in os.getloadavg()],
                command="python benchmarks/engine.py " + " ".join(
                    argv if argv is not None else sys.argv[1:]),
                sizes=sizes, repeats=repeats)
    if numba.config.NUMBA_NUM_THREADS < 2:
        log("NUMBA_NUM_THREADS < 2: the 2-thread cases are skipped")
        threads = (1,)
    compile_recs, packing_recs, pymunk_recs, other_recs = [], [], [], []

    if not args.no_compile:
        log("compile time: fresh subprocesses (cold, then warm cache)")
        compile_recs.append(dict(empty, kind="compile", **measure_compile()))

    cache = Path(args.cache).expanduser()
    bases = {}
    for n in sizes:
        base, info = packing(n, cache)
        bases[n] = base
        packing_recs.append(dict(empty, kind="packing", n_particles=n,
                                 n_pairs=int(len(base.neighbours.pairs)), **info))

    step_recs = []
    pymunk_rates = {}

    def record(n, label, effects, scene, load, cases, steps, res):
        # under load, short pairs of the default and the serial case judge "default >= serial"
        pairs = paired_blocks(cases, n_pairs) if load == "loaded" else {}
        for (t, mode), case in cases.items():
            r = res[(t, mode)]
            sim = _sim_of(case)
            rec = dict(kind="step", scene=scene, load=load, n_particles=n, threads=t,
                       effect_set=label, effects=effects, mode=mode,
                       variant=variant_of(case, mode),
                       particle_steps_per_s=r["median"], min=r["min"], max=r["max"],
                       samples=r["samples"], particle_steps_per_cpu_s=r["per_cpu_s"],
                       ms_per_step=1e3 * n / r["median"], steps_per_block=steps,
                       repeats=repeats, rebuilds_per_1000_steps=r["rebuilds_per_1000_steps"],
                       coordination_number=sim.coordination_number(),
                       bytes_per_particle=None, pymunk_ratio=None)
            if mode == "default":
                rec.update(pairs)
            step_recs.append(rec)
            log(f"{scene:7s} N={n:6d} {label:24s} {load:6s} {t} thread(s) {rec['variant']:19s}: "
                f"{r['median'] / 1e6:.3f} M particle-steps/s ({r['min'] / 1e6:.3f}-"
                f"{r['max'] / 1e6:.3f}), {r['per_cpu_s'] / 1e6:.3f} M per CPU-s, "
                f"{r['rebuilds_per_1000_steps']:.1f} rebuilds/1000 steps")
        if meta["threading_layer"] == "unknown":
            with contextlib.suppress(Exception):
                meta["threading_layer"] = numba.threading_layer()

    loads = ("quiet",) if args.no_loaded else ("quiet", "loaded")
    for load in loads:
        with spinner(load == "loaded") as pid:
            if pid is not None:
                log(f"loaded cases: a spinning process (pid {pid}) holds one core")
            for n in sizes:
                base = bases[n]
                steps = max(20, int(budget / n))
                sets = effect_sets((*box_extent(base), base.dt))
                labels = ["friction"]
                if args.sets:
                    labels = [x for x in args.sets if x in sets]
                elif load == "quiet":
                    labels = list(sets) if n == big and not args.quick else ["contacts", "friction"]
                for label in labels:
                    sims = case_sims(base, sets[label], threads,
                                     parallel_on_1=label == "friction" and load == "quiet")
                    res = time_blocks(sims, steps, repeats)
                    record(n, label, describe(sets[label]), "packing", load, sims, steps, res)
                    if load == "quiet" and label == "friction":
                        last = sims[(1, "serial")]
                        for rec in step_recs[-len(sims):]:
                            rec["bytes_per_particle"] = sum(array_inventory(last).values()) / n
                    del sims
            for n in biaxial_sizes:
                log(f"biaxial N={n} ({load}): BiaxialTest of {BIAXIAL_TILES[n]} copies of the "
                    f"shipped specimen")
                tests = biaxial_cases(n, threads)
                steps = max(20, int(budget / n))
                res = time_blocks(tests, steps, repeats)
                record(n, "BiaxialTest (membrane, platens)", describe(
                    next(iter(tests.values())).sim.scene.effects), "biaxial", load, tests, steps,
                    res)
                del tests
    if not args.no_pymunk:
        for n in sizes:
            base = bases[n]
            psteps = max(3, int(budget / 10 / n))
            for variant, threaded in (("default Space", False),
                                      ("threaded Space, 2 threads", True)):
                log(f"pymunk N={n} ({variant}): blocks of {psteps} steps")
                r = time_pymunk(base, base.dt, psteps, repeats if not threaded else 3, threaded)
                if not threaded:
                    pymunk_rates[n] = r["median"]
                pymunk_recs.append(dict(
                    empty, kind="pymunk", n_particles=n, threads=2 if threaded else 1,
                    variant=variant, effects=["pymunk, iterations=10, friction 0.3, no gravity"],
                    particle_steps_per_s=r["median"], steps_per_block=psteps,
                    **{k: v for k, v in r.items() if k != "median"}))
                log(f"  {r['median'] / 1e6:.3f} M particle-steps/s "
                    f"({r['min'] / 1e6:.3f}-{r['max'] / 1e6:.3f}), z = {r['coordination_number']}")
    if not args.no_variants and len(threads) == 2:
        n = VARIANT_N if VARIANT_N in sizes else big
        steps = max(20, int(budget / n))
        for name, env in env_variants().items():
            for load in loads:
                log(f"N={n} friction with {name}, {load} (subprocess)")
                try:
                    res = measure_env_variant(env, n, "friction", steps, 3, cache,
                                              load == "loaded")
                except RuntimeError as exc:
                    log(f"  failed: {exc}")
                    continue
                for key, r in res.items():
                    if key == "threading_layer":
                        continue
                    t, mode = key.split()
                    step_recs.append(dict(
                        kind="step", scene="packing", load=load, n_particles=n,
                        threads=int(t), effect_set=f"friction [{name}]", env=env,
                        threading_layer=res["threading_layer"],
                        effects=describe(effect_sets()["friction"]), mode=mode,
                        variant=r["variant"], particle_steps_per_s=r["median"], min=r["min"],
                        max=r["max"], samples=r["samples"],
                        particle_steps_per_cpu_s=r["per_cpu_s"],
                        ms_per_step=1e3 * n / r["median"], steps_per_block=steps, repeats=3,
                        rebuilds_per_1000_steps=r["rebuilds_per_1000_steps"],
                        coordination_number=None, bytes_per_particle=None, pymunk_ratio=None))
                    log(f"  {t} thread(s) {r['variant']}: {r['median'] / 1e6:.3f} M "
                        f"particle-steps/s, {r['per_cpu_s'] / 1e6:.3f} M per CPU-s")
    for rec in step_recs + pymunk_recs:
        if rec["n_particles"] in pymunk_rates:
            rec["pymunk_ratio"] = rec["particle_steps_per_s"] / pymunk_rates[rec["n_particles"]]

    headline = effect_sets()["friction"]
    for n in sizes:
        log(f"memory N={n}")
        set_threads(max(threads))
        sim, mem = memory(bases[n], headline)
        other_recs.append(dict(empty, kind="memory", effect_set="friction",
                               effects=describe(headline),
                               bytes_per_particle=mem["arrays_bytes_per_particle"], **mem))
        del sim
    n = big
    log(f"kernel profile N={n}")
    for p in profile(case_sims(bases[n], headline, threads, parallel_on_1=True),
                     max(20, int(budget / n))).values():
        other_recs.append(dict(empty, kind="profile", n_particles=n, effect_set="friction",
                               effects=describe(headline),
                               particle_steps_per_s=n * 1e3 / p["total_ms"], **p))
    base = bases[big]
    sets = effect_sets((*box_extent(base), base.dt))
    for label in ("all", "contacts"):
        log(f"determinism N={big} '{label}'")
        d = determinism(base, sets[label], 200)
        other_recs.append(dict(empty, kind="determinism", n_particles=big, threads=[1, 2],
                               effect_set=label, effects=describe(sets[label]), **d))
        log(f"  identical: {d['identical']}")

    meta["loadavg_end"] = [round(x, 2) for x in os.getloadavg()]
    meta["wall_s"] = time.perf_counter() - T0
    records = compile_recs + packing_recs + step_recs + pymunk_recs + other_recs

    checks = []

    def rate(scene, n, load, threads, mode, label="friction", key="particle_steps_per_s"):
        for r in step_recs:
            if (r["scene"], r["n_particles"], r["load"], r["threads"], r["mode"],
                    r["effect_set"]) == (scene, n, load, threads, mode, label):
                return r.get(key)
        return None

    def paired(scene, n, load, label="friction"):
        """Default (2 threads) over serial: the short paired blocks where measured (loaded),
        else the ratios of their long blocks in each repeat (seconds apart, so that a
        drift of the machine's speed between repeats, 2 x within a minute on some VMs,
        cancels): an array, or None if not measured."""
        q = rate(scene, n, load, 2, "default", label, key="paired_ratios")
        if q:
            return np.asarray(q)
        d = rate(scene, n, load, 2, "default", label, key="samples")
        s1 = rate(scene, n, load, 1, "serial", label, key="samples")
        if not d or not s1:
            return None
        return np.asarray(d) / np.asarray(s1)

    def not_slower(what, q):
        """Under load the default runs serial's kernels, so "default >= serial" is asked as:
        paired median >= 1, or the blocks show it above 0.99 x serial (one-sided Wilcoxon
        signed-rank test of q > 0.99, p < 0.05; of 5 long blocks only when all 5 are)."""
        from scipy.stats import wilcoxon
        med = float(np.median(q))
        p = float(wilcoxon(q - 0.99, alternative="greater").pvalue) if len(q) >= 5 else 1.0
        checks.append((f"{what}: default >= serial, or within 1 % shown by {len(q)} paired "
                       f"blocks (median {med:.4f}, p(not above 0.99) = {p:.2g})", med,
                       med >= 1.0 or p < 0.05))

    serial18 = rate("packing", 18000, "quiet", 1, "serial")
    if serial18:
        checks.append(("18000 dense pentagons, friction, 1 core (serial kernels) >= 2.0 M "
                       "particle-steps/s", serial18 / 1e6, serial18 >= 2.0e6))
    for n in sizes:
        q = paired("packing", n, "quiet")
        if q is not None and n >= 4500:
            med = float(np.median(q))
            checks.append((f"N={n} friction, quiet: default (2 threads) >= 1.8 x serial "
                           f"(paired blocks)", med, med >= 1.8))
        q = paired("packing", n, "loaded")
        if q is not None:
            not_slower(f"N={n} friction, loaded", q)
    for n in biaxial_sizes:
        for load in loads:
            pk = rate("packing", n, load, 1, "serial", key="particle_steps_per_cpu_s")
            bx = rate("biaxial", n, load, 1, "serial", "BiaxialTest (membrane, platens)",
                      key="particle_steps_per_cpu_s")
            if pk and bx:
                checks.append((f"N={n} {load}: biaxial scene cost per particle-step <= 1.25 x "
                               f"the packing's (serial, per CPU-s)", pk / bx, pk / bx <= 1.25))
            q = paired("biaxial", n, load, "BiaxialTest (membrane, platens)")
            if q is not None and load == "loaded":
                not_slower(f"biaxial N={n} loaded", q)
    for r in packing_recs:
        if r["n_particles"] == 18000 and not r["cached"]:
            g = r.get("generation_with_tile_seconds", r["generation_seconds"])
            checks.append(("packing N=18000 generated without a cache in <= 300 s", g,
                           g <= 300.0))
    for r in records:
        if r["kind"] == "memory":
            checks.append((f"memory N={r['n_particles']} <= 2048 B/particle",
                           r["bytes_per_particle"], r["bytes_per_particle"] <= 2048))
        if r["kind"] == "compile":
            tot = r["cold"]["process_wall_s"]
            checks.append(("first-run compile (cold subprocess, all effect sets) < 60 s", tot,
                           tot < 60.0))
        if r["kind"] == "determinism":
            checks.append((f"1 vs 2 threads bitwise identical ('{r['effect_set']}')",
                           r["max_abs_position_difference"], r["identical"]))
    meta["targets"] = [dict(target=c, value=float(v), met=bool(ok)) for c, v, ok in checks]
    records.insert(0, meta)

    md = markdown(records, meta)
    md += "\nTargets:\n\n" + "\n".join(
        f"- {'met' if ok else 'MISSED'}: {c} (measured {v:.4g})" for c, v, ok in checks) + "\n"
    print(md)
    if args.markdown:
        Path(args.markdown).write_text(md)
    if args.json:
        Path(args.json).write_text(json.dumps(records, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
