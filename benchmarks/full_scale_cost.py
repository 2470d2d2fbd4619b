#!/usr/bin/env python
"""What the full-scale size effect costs, projected from a measured partial run of each phase.

    python benchmarks/full_scale_cost.py                 # 3000 steps per phase (~5 min)
    python benchmarks/full_scale_cost.py --steps 1000 --json cost.json

The full experiment (specimen A of 18000 pentagons, B 9000 and C 4500 trimmed from it,
to 24 %) does not fit a session here, so each of its phases runs for ``--steps`` steps
at its full size, on one thread as the experiment's jobs do, and the whole is projected:

* the biaxial test: the member's own configuration (``experiments/paper.py
  member_config``: preset, density scaling, strain rate) on 18000 pentagons made of
  copies of the shipped specimen (``benchmarks/engine.py biaxial_specimen``); the steps
  to 24 % are the plan's (the probe's critical step x ``NETWORK_STEP_FACTOR``);
* the consolidation: the same 18000 pentagons servo-compressed at sigma0;
* the deposit: specimen A's deposit (``Protocol.deposit_size``) pluviated from the start.
  Its first steps rain particles that barely touch, so their cost understates a deposit's;
  the projection takes the larger of it and the consolidation's cost per particle-step.

The steps a deposit and a consolidation take at 18000 were not measured; the projection
uses the plan's (``paper.PREDICTED_DEPOSITION_STEPS_PER_FALL`` x ``specimen.fall_steps``,
``PREDICTED_CONSOLIDATION_STEPS``, x ``PREDICTED_RESTRAINED_FACTOR`` when restrained).
CPU times: run on a loaded machine, the CPU cost per step is what stays comparable.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "benchmarks"), str(ROOT / "experiments")]


def _timed(fn):
    wall, cpu = time.perf_counter(), time.process_time()
    result = fn()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def _paper_config():
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    import _config
    import paper

    _config.register()
    _config.register_paper()
    paper._register_resolvers()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("paper", overrides=["experiment=size_effect", "scale=full"])
    return OmegaConf.to_object(cfg)


def measure(steps: int) -> dict:
    """CPU and wall seconds of ``steps`` steps of each phase at full size."""
    import biaxial
    import paper
    from engine import biaxial_specimen

    import warnings

    from dembench.specimen import RAIN_DEFAULTS, consolidate, fall_steps, pluviate

    cfg = _paper_config()
    protocol = paper.protocol_of(cfg)
    member = protocol.members()[0]                       # specimen A
    bcfg = paper.member_config(cfg, member, None)
    specimen = biaxial_specimen(18000)
    specimen.attrs["normal_stiffness"] = bcfg.material.normal_stiffness
    factory = biaxial.LoadingFactory()
    test = factory.build(bcfg, factory.specimen(bcfg, specimen), None)
    test.run(20, progress=False)
    out = {}
    _, wall, cpu = _timed(lambda: test.run(steps, progress=False))
    out["test"] = dict(n=specimen.n, steps=steps, wall=wall, cpu=cpu)
    sp, wall, cpu = _timed(lambda: consolidate(specimen, protocol.sigma0,
                                               protocol.consolidation_friction,
                                               normal_stiffness=protocol.normal_stiffness,
                                               max_steps=steps, tolerance=1e-12,
                                               rotation=protocol.consolidation.get("rotation",
                                                                                   "free")))
    out["consolidation"] = dict(n=specimen.n, steps=int(sp.attrs["consolidation_steps"]),
                                wall=wall, cpu=cpu)
    n_dep, aspect = protocol.deposit_size()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)       # not settled: cut short on purpose
        _, wall, cpu = _timed(lambda: pluviate(n_dep, height_to_width=aspect, seed=protocol.seed,
                                               max_steps=steps, **protocol.pluviation))
    out["deposit"] = dict(n=n_dep, steps=steps, wall=wall, cpu=cpu)
    for row in out.values():
        row["cpu_per_particle_step"] = row["cpu"] / (row["n"] * row["steps"])
    out["plan"] = dict(test_steps=paper.member_prediction(cfg, protocol, member, True)["steps"],
                       deposition_steps=round(paper.PREDICTED_DEPOSITION_STEPS_PER_FALL * fall_steps(
                           n_dep, height_to_width=aspect, seed=protocol.seed,
                           **{k: v for k, v in protocol.pluviation.items() if k in RAIN_DEFAULTS})),
                       consolidation_steps=round(paper.PREDICTED_CONSOLIDATION_STEPS * (
                           paper.PREDICTED_RESTRAINED_FACTOR
                           if protocol.consolidation.get("rotation") == "restrained" else 1.0)),
                       sizes=[m.n_particles for m in protocol.members()], deposit=n_dep)
    return out


def project(measured: dict) -> dict:
    """CPU hours of each phase and member, and the wall time on two jobs."""
    plan = measured["plan"]
    test_cost = measured["test"]["cpu_per_particle_step"]
    con_cost = measured["consolidation"]["cpu_per_particle_step"]
    dep_cost = max(measured["deposit"]["cpu_per_particle_step"], con_cost)
    deposit = plan["deposit"] * plan["deposition_steps"] * dep_cost
    rows = {}
    for n in plan["sizes"]:
        rows[n] = dict(consolidation=n * plan["consolidation_steps"] * con_cost,
                       test=n * plan["test_steps"] * test_cost)
    a = max(plan["sizes"])
    # A's chain (deposit, its consolidation, its test) against the others on the second job
    others = sum(r["consolidation"] + r["test"] for n, r in rows.items() if n != a)
    wall = deposit + max(rows[a]["consolidation"] + rows[a]["test"], others)
    total = deposit + sum(r["consolidation"] + r["test"] for r in rows.values())
    return dict(deposit=deposit, members=rows, total_cpu=total, wall_two_jobs=wall)


def table(measured: dict, projected: dict) -> str:
    lines = ["| phase | particles | steps run | CPU s | wall s | M particle-steps per CPU-s |",
             "|---|---:|---:|---:|---:|---:|"]
    for name in ("deposit", "consolidation", "test"):
        r = measured[name]
        lines.append(f"| {name} | {r['n']} | {r['steps']} | {r['cpu']:.1f} | {r['wall']:.1f} | "
                     f"{1e-6 / r['cpu_per_particle_step']:.3f} |")
    p = measured["plan"]
    lines += ["", f"Projected (plan: {p['test_steps']} test steps to 24 %, {p['deposition_steps']} "
                  f"deposition and {p['consolidation_steps']} consolidation steps):", "",
              "| member | consolidation CPU h | test CPU h |", "|---|---:|---:|"]
    for n, r in projected["members"].items():
        lines.append(f"| {n} | {r['consolidation'] / 3600:.2f} | {r['test'] / 3600:.2f} |")
    lines += ["", f"deposit of {p['deposit']}: {projected['deposit'] / 3600:.2f} CPU h; all: "
                  f"{projected['total_cpu'] / 3600:.2f} CPU h, {projected['wall_two_jobs'] / 3600:.2f} h "
                  f"of wall time on two free cores (run analysis not included)"]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=3000, help="steps of each phase (default 3000)")
    ap.add_argument("--json", type=Path, help="write the measurements and the projection here")
    args = ap.parse_args(argv)
    if args.steps < 100:
        ap.error(f"--steps = {args.steps}: allowed range >= 100")
    if os.environ.get("NUMBA_NUM_THREADS") != "1":
        import numba
        numba.set_num_threads(1)            # as the experiment's jobs run
    measured = measure(args.steps)
    projected = project(measured)
    print(table(measured, projected), flush=True)
    if args.json is not None:
        args.json.write_text(json.dumps(dict(measured=measured, projected=projected), indent=1,
                                        default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
