#!/usr/bin/env python
"""Does the bedding survive consolidation? Free against restrained rotation, per delta.

    python benchmarks/specimen_fabric.py --n 200 --deltas 0 45 90
    python benchmarks/specimen_fabric.py --deposit outputs/experiments/size_effect_reduced/deposits/deposit_rep_0_seed_0.nc
    python benchmarks/specimen_fabric.py --n 500 --json fabric.json
    python benchmarks/specimen_fabric.py --modes restrained --release-friction 0.03
    python benchmarks/specimen_fabric.py --deposition-friction 0.1 --friction 0

For each delta the deposit (pluviated with ``--seed``, or read from ``--deposit``) is
turned by delta and trimmed to ``--n`` pentagons at H/W 2.2, as the bedding sweep
does (``dembench.experiment.trimmed_specimen``), then consolidated to 100 kPa at
friction ``--friction`` (0.03) with ``rotation="free"`` and with ``rotation="restrained"``
(``dembench.specimen.consolidate``; its default tolerances unless ``--short``, the
experiments' smoke settings). The table gives the long-axis direction's deviation
from delta and the anisotropy against the trimmed specimen's, before and after,
the void ratio (box definition, and e0 = ``initial_void_ratio`` on the outline and
the interior definitions), the steps and the CPU time: what the issue's
criteria (2 deg, 10 %) ask, and what keeping them costs.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="pentagons per specimen (default 200)")
    ap.add_argument("--deltas", type=float, nargs="+", default=[0.0, 45.0, 90.0])
    ap.add_argument("--seed", type=int, default=0, help="pluviation seed (without --deposit)")
    ap.add_argument("--deposit", type=Path, default=None,
                    help="a deposit file to trim from; pluviated and saved there if it does not exist")
    ap.add_argument("--modes", nargs="+", default=["free", "restrained"])
    ap.add_argument("--release-friction", type=float, default=None,
                    help="friction of the restrained mode's release (default: consolidate's)")
    ap.add_argument("--deposition-friction", type=float, default=0.5,
                    help="interparticle friction while pluviating (default pluviate's 0.5)")
    ap.add_argument("--friction", type=float, default=0.03,
                    help="interparticle friction while consolidating (default 0.03)")
    ap.add_argument("--short", action="store_true",
                    help="the smoke experiments' consolidation (30000 steps, 5 %%, kinetic 1e-3)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)

    from dembench.experiment import Protocol, nearest_angle
    from dembench.specimen import (Specimen, consolidate, initial_void_ratio, pluviate, rotate,
                                   trim)

    if args.deposit is not None and args.deposit.exists():
        dep = Specimen.load(args.deposit)
    else:
        # the bedding sweep's deposit for these angles (every turned specimen fits)
        n_dep, aspect = Protocol("bedding_sweep", tuple(args.deltas), 1, n_particles=args.n).deposit_size()
        t0 = time.process_time()
        dep = pluviate(n_dep, height_to_width=aspect, seed=args.seed,
                       friction=args.deposition_friction)
        print(f"deposit: {n_dep} pentagons at friction {args.deposition_friction:g}, "
              f"{time.process_time() - t0:.0f} CPU-s", flush=True)
        if args.deposit is not None:
            dep.save(args.deposit)
    print(f"deposit: e (box) {dep.void_ratio:.4f}, long axes at {dep.orientation_fabric()[0]:.2f} "
          f"deg, anisotropy {dep.orientation_fabric()[1]:.3f}", flush=True)
    kw = dict(tolerance=0.05, kinetic_tolerance=1e-3, max_steps=30000) if args.short else {}
    def deviation(angle, delta):
        return nearest_angle(angle, delta) - delta            # deg, in [-90, 90)

    rows = []
    head = ("delta", "mode", "trimmed dev", "trimmed a", "after dev", "after a", "a change",
            "spring-stage dev", "e (box)", "e0", "e0 interior", "steps", "CPU s", "2 deg / 10 %")
    print(" | ".join(head), flush=True)
    for delta in args.deltas:
        cut = trim(rotate(dep, delta), args.n, 2.2)
        a0, i0 = cut.orientation_fabric()
        for mode in args.modes:
            t0 = time.process_time()
            extra = (dict(release_friction=args.release_friction)
                     if mode == "restrained" and args.release_friction is not None else {})
            sp = consolidate(cut, 1e5, args.friction, rotation=mode, **kw, **extra)
            cpu = time.process_time() - t0
            a1, i1 = sp.orientation_fabric()
            row = dict(delta=delta, mode=mode, n=args.n,
                       release_friction=sp.attrs.get("release_friction"),
                       trimmed_deviation=deviation(a0, delta),
                       trimmed_anisotropy=i0, deviation=deviation(a1, delta), anisotropy=i1,
                       anisotropy_change=i1 / i0 - 1.0,
                       spring_stage_deviation=deviation(sp.attrs["restrained_delta"], delta)
                       if mode == "restrained" else None,
                       void_ratio=sp.void_ratio, initial_void_ratio=initial_void_ratio(sp),
                       initial_void_ratio_interior=initial_void_ratio(sp, "interior"),
                       steps=int(sp.attrs["consolidation_steps"]),
                       converged=int(sp.attrs["converged"]), cpu_s=cpu,
                       turn_median=sp.attrs["turn_median"])
            row["meets"] = bool(abs(row["deviation"]) <= 2.0 and abs(row["anisotropy_change"]) <= 0.10)
            rows.append(row)
            spring = "-" if row["spring_stage_deviation"] is None else f"{row['spring_stage_deviation']:+.2f}"
            print(f"{delta:g} | {mode} | {row['trimmed_deviation']:+.2f} | {i0:.3f} | "
                  f"{row['deviation']:+.2f} | {i1:.3f} | {row['anisotropy_change']:+.1%} | {spring} | "
                  f"{row['void_ratio']:.4f} | {row['initial_void_ratio']:.4f} | "
                  f"{row['initial_void_ratio_interior']:.4f} | {row['steps']} | {cpu:.0f} | "
                  f"{'yes' if row['meets'] else 'no'}", flush=True)
    if args.json is not None:
        tmp = args.json.with_name(args.json.name + ".tmp")
        tmp.write_text(json.dumps(dict(rows=rows, args={k: str(v) for k, v in vars(args).items()},
                                       load_average=os.getloadavg()), indent=1))
        tmp.replace(args.json)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
