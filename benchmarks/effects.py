#!/usr/bin/env python
"""Per-step cost of the effects a scene names, and of effects present at zero magnitude.

    python benchmarks/effects.py                       # 3000 pentagons, 7 repeats
    python benchmarks/effects.py --particles 1000 --repeats 3 --block 50
    python benchmarks/effects.py --variant serial --json out.json

The step is compiled from exactly the effects a scene names (numba specialises
every kernel on ``None`` vs array arguments), so an effect that is not named
should cost nothing. Two tables show it:

1. cumulative effect sets on one dense packing: contacts only, + friction,
   + gravity, + local damping, + contact damping, + membrane pressure;
2. pairs "absent" vs "present at zero magnitude" (Gravity((0, 0)),
   LocalDamping(0), ContactDamping(restitution=1), ContactFriction(0),
   MembranePressure(0)): the zero effect does the work of the effect (its
   branch is compiled in) without changing the result (checked bitwise here,
   asserted in tests/stability/test_effects_zero.py), so the difference in
   cost is what naming an effect costs, and "absent" is the baseline.

Method: a packing of ``--particles`` pentagons brought near jamming by affine
pre-compression (``dembench.validation.scenes.precompress``, cached under ``--cache``),
walls fixed, small random velocities so that contacts change and the Verlet
lists are rebuilt now and then. All scenes use the same time step (0.2 x the
critical step with friction), start from the same state, warm up for
``--warmup`` steps (which also compiles their specialisation), then run
``--repeats`` blocks of ``--block`` steps each; the blocks of all scenes are
interleaved (round robin) so that changes in the load of this shared machine
fall on all of them alike. Reported: median ms per step, the spread
(min-max of the blocks), particle-steps per second from the median.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from dembench.engine import (ContactDamping, ContactFriction, ContactLaw, Gravity,  # noqa: E402
                             LineWall, LocalDamping, MembranePressure, Particles, Scene,
                             Simulation)
from dembench.packing import lattice_box  # noqa: E402
from dembench.validation.scenes import precompress  # noqa: E402

SIZE = 1e-2
KN = 1e8
PRESSURE = 1e5


def packing(n, seed, cache):
    """(particles, walls) of a dense packing, from the cache when it is there."""
    path = Path(cache) / f"effects-packing-n{n}-s{seed}-kn{KN:g}.npz"
    particles, walls = lattice_box(n, SIZE, spacing=1.02, size_spread=0.2, seed=seed)
    if path.exists():
        z = np.load(path)
        pos, ang, points = z["pos"], z["ang"], z["wall_points"]
    else:
        t0 = time.perf_counter()
        dense, dense_walls, stages = precompress(particles, walls, KN, PRESSURE, strain=0.02,
                                                 relax=200, z_stop=3.0)
        pos, ang = dense.positions, dense.angles
        points = np.array([w.point for w in dense_walls])
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, pos=pos, ang=ang, wall_points=points)
        print(f"# packing of {n}: {stages} pre-compression stages in "
              f"{time.perf_counter() - t0:.0f} s, cached in {path}", file=sys.stderr)
    walls = [LineWall(points[k], w.normal, name=w.name) for k, w in enumerate(walls)]
    rng = np.random.default_rng(seed + 1)
    vel = rng.normal(0.0, 0.02, (n, 2))
    vel -= vel.mean(axis=0)
    return Particles(particles.shapes, particles.shape_index, pos, ang, vel), walls


FRICTION = ContactFriction(0.3)

SETS = [
    ("contacts only", []),
    ("+ friction", [FRICTION]),
    ("+ gravity", [FRICTION, Gravity()]),
    ("+ local damping", [FRICTION, Gravity(), LocalDamping(0.7)]),
    ("+ contact damping", [FRICTION, Gravity(), LocalDamping(0.7), ContactDamping(0.5)]),
    ("+ membrane pressure", [FRICTION, Gravity(), LocalDamping(0.7), ContactDamping(0.5),
                             MembranePressure(PRESSURE)]),
]

PAIRS = [
    ("Gravity((0, 0))", [], [Gravity((0.0, 0.0))]),
    ("LocalDamping(0)", [], [LocalDamping(0.0)]),
    ("ContactDamping(restitution=1)", [FRICTION], [FRICTION, ContactDamping(1.0)]),
    ("ContactFriction(0)", [], [ContactFriction(0.0)]),
    ("MembranePressure(0)", [], [MembranePressure(0.0)]),
]


def state(sim):
    st = sim.state
    return np.concatenate([st.positions.ravel(), st.angles, st.velocities.ravel(), st.spins])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--block", type=int, default=100, help="steps per timed block")
    ap.add_argument("--warmup", type=int, default=100)
    ap.add_argument("--variant", choices=["auto", "serial", "parallel"], default="auto",
                    help="kernel variant (auto: the Simulation's default for this N)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cache", default=os.path.expanduser("~/.cache/dembench"))
    ap.add_argument("--json", help="write the records to this file")
    args = ap.parse_args(argv)

    import numba
    particles, walls = packing(args.particles, args.seed, args.cache)
    law = ContactLaw(KN)
    dt = 0.2 * Simulation(Scene(particles, law, walls, [FRICTION])).critical_dt
    parallel = {"auto": None, "serial": False, "parallel": True}[args.variant]

    scenes = [(label, effects) for label, effects in SETS]
    for label, absent, present in PAIRS:
        scenes.append((f"{label}: absent", absent))
        scenes.append((f"{label}: at zero", present))
    sims = {}
    for label, effects in scenes:
        sim = Simulation(Scene(particles, law, walls, list(effects)), dt=dt, parallel=parallel)
        sim.run(args.warmup, progress=False)
        sims[label] = sim
    load0 = os.getloadavg()
    samples = {label: [] for label, _ in scenes}
    for _ in range(args.repeats):
        for label, _ in scenes:
            sim = sims[label]
            t0 = time.perf_counter()
            sim.run(args.block, progress=False)
            samples[label].append((time.perf_counter() - t0) / args.block)
    load1 = os.getloadavg()

    first = sims[scenes[0][0]]
    variant = "parallel" if first.parallel else "serial"
    print(f"# {args.particles} pentagons, z = {first.coordination_number():.2f}, dt = {dt:.3g} s, "
          f"{variant} kernels, numba threads {numba.get_num_threads()}; "
          f"{args.repeats} x {args.block} steps after {args.warmup} warm-up; "
          f"load average {load0[0]:.2f} -> {load1[0]:.2f} ({os.cpu_count()} cores); "
          f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"numba {numba.__version__}")
    records = []

    def row(label, base=None):
        t = np.array(samples[label])
        med = float(np.median(t))
        rec = dict(scene=label, ms_per_step=1e3 * med, min_ms=1e3 * float(t.min()),
                   max_ms=1e3 * float(t.max()), particle_steps_per_s=args.particles / med,
                   rebuilds=sims[label].neighbours.n_rebuilds)
        if base is not None:
            rec["vs_baseline"] = med / float(np.median(samples[base]))
        records.append(rec)
        return rec

    print("\n## Cumulative effect sets\n")
    print("| scene | ms / step (median) | blocks min-max | particle-steps/s | vs contacts only |")
    print("|---|---|---|---|---|")
    for label, _ in SETS:
        r = row(label, SETS[0][0])
        print(f"| {label} | {r['ms_per_step']:.3f} | {r['min_ms']:.3f}-{r['max_ms']:.3f} | "
              f"{r['particle_steps_per_s']:.3g} | {r['vs_baseline']:.3f} |")
    print("\n## Absent vs present at zero magnitude\n")
    print("| effect | absent ms / step | at zero ms / step | at zero / absent | "
          "absent blocks min-max | same result (bitwise) |")
    print("|---|---|---|---|---|---|")
    for label, _, _ in PAIRS:
        a = row(f"{label}: absent")
        z = row(f"{label}: at zero", f"{label}: absent")
        same = bool(np.array_equal(state(sims[f"{label}: absent"]),
                                   state(sims[f"{label}: at zero"])))
        z["same_result"] = same
        print(f"| {label} | {a['ms_per_step']:.3f} | {z['ms_per_step']:.3f} | "
              f"{z['vs_baseline']:.3f} | {a['min_ms']:.3f}-{a['max_ms']:.3f} | "
              f"{'yes' if same else 'NO'} |")
    if args.json:
        meta = dict(particles=args.particles, repeats=args.repeats, block=args.block,
                    warmup=args.warmup, variant=variant, threads=numba.get_num_threads(),
                    load_before=load0, load_after=load1, cpu_count=os.cpu_count(),
                    machine=platform.machine(), python=platform.python_version(),
                    numba=numba.__version__, dt=dt)
        Path(args.json).write_text(json.dumps(dict(meta=meta, records=records), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
