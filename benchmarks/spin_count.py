#!/usr/bin/env python
"""How long idle OpenMP workers should spin: libgomp's spin count, quiet and loaded.

    python benchmarks/spin_count.py                       # 1500 4500 18000, two rounds
    python benchmarks/spin_count.py --sizes 1500 --rounds 1 --spins 0 1000 300000
    python benchmarks/spin_count.py --wait-policy ''       # the spin counts without PASSIVE

For each spin count (``GOMP_SPINCOUNT``, beside ``OMP_WAIT_POLICY=PASSIVE`` or the
``--wait-policy`` given; 0 is PASSIVE alone, the engine's choice before 2026-12-24;
libgomp takes the spin count over the policy) and each packing size a fresh
subprocess times the friction packing of ``benchmarks/engine.py`` (its cache) on one
thread, on two threads with the parallel kernels, and on two threads with the default
choice, with and without a second process spinning on one core. The table gives each
two-thread rate over the one-thread rate of the same subprocess. ``dembench._numba``
sets the count the table supports (1000) unless either variable is set.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import engine  # noqa: E402  (the packings, the timed blocks and the case subprocess)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1500, 4500, 18000])
    ap.add_argument("--spins", type=int, nargs="+", default=[0, 300, 1000, 3000, 10000, 300000])
    ap.add_argument("--wait-policy", default="PASSIVE",
                    help="OMP_WAIT_POLICY beside each spin count ('' for none: libgomp warns)")
    ap.add_argument("--rounds", type=int, default=2, help="repetitions of the whole table")
    ap.add_argument("--repeats", type=int, default=3, help="timed blocks per mode")
    ap.add_argument("--cache", default=str(Path.home() / ".cache" / "dembench"))
    args = ap.parse_args(argv)
    cache = Path(args.cache).expanduser()
    for n in args.sizes:
        engine.packing(n, cache)            # generate outside the timed subprocesses
    print(f"load average at the start {os.getloadavg()}")
    print("| round | load | N | spins | 1 thread, M particle-steps/s | parallel / 1 thread "
          "| default / 1 thread (ended on) |")
    print("|---:|---|---:|---:|---:|---:|---|")
    for k in range(args.rounds):
        for loaded in (False, True):
            for n in args.sizes:
                steps = max(20, int(2e6 / n))
                for spins in args.spins:
                    env = dict(OMP_WAIT_POLICY=args.wait_policy, GOMP_SPINCOUNT=str(spins))
                    r = engine.measure_env_variant(env, n, "friction", steps, args.repeats,
                                                   cache, loaded)
                    one, par, dflt = (r[key]["median"] for key in
                                      ("1 serial", "2 parallel", "2 default"))
                    print(f"| {k + 1} | {'loaded' if loaded else 'quiet'} | {n} | {spins} | "
                          f"{one / 1e6:.3f} | {par / one:.2f} | {dflt / one:.2f} "
                          f"({r['2 default']['variant'].split()[-1]}) |", flush=True)
    print(f"load average at the end {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
