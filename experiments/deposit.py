"""Deposition demo: pentagons poured into a box settle under gravity.

    python experiments/deposit.py                 # defaults (conf/deposit.yaml)
    python experiments/deposit.py n_particles=800 friction=0.3

Writes, in the Hydra run directory: ``deposit.png`` (final packing coloured by
particle rotation, and the energy bookkeeping over time), ``energy.csv`` and
``checkpoint.npz`` (resume with ``dembench.engine.Simulation.from_checkpoint``).
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass
from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf

from dembench.engine import (ContactDamping, ContactFriction, ContactLaw, Gravity, LineWall, Scene,
                             Simulation, Trigger)
from dembench.geometry import world_vertices
from dembench.packing import lattice_box


@dataclass
class DepositConfig:
    n_particles: int = 400
    columns: int = 20
    size: float = 0.01            # mean equivalent diameter, m
    size_spread: float = 0.3      # sizes uniform in size * (1 +- spread)
    aspect_ratio: float = 1.4
    density: float = 2650.0       # kg/m^3
    normal_stiffness: float = 1e7  # k_n, Pa
    friction: float = 0.5
    wall_friction: float = 0.2
    restitution: float = 0.3
    seconds: float = 0.6          # simulated time, s
    output_every: int = 250       # steps between energy records
    seed: int = 0


ConfigStore.instance().store(name="deposit_schema", node=DepositConfig)


def build(cfg: DepositConfig) -> Simulation:
    particles, walls = lattice_box(cfg.n_particles, cfg.size, spacing=1.1, width=cfg.columns,
                                   size_spread=cfg.size_spread, aspect_ratio=cfg.aspect_ratio,
                                   seed=cfg.seed, density=cfg.density, speed=0.05)
    walls = [LineWall(w.point, w.normal, friction=cfg.wall_friction, name=w.name)
             for w in walls if w.name != "top"]
    scene = Scene(particles, ContactLaw(cfg.normal_stiffness), walls,
                  [Gravity(), ContactFriction(cfg.friction), ContactDamping(cfg.restitution)])
    return Simulation(scene)


def figure(sim: Simulation, records, path: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from dembench.viz.figures import draw_particles, draw_walls

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 5.5), gridspec_kw=dict(width_ratios=[1.1, 1]))
    bodies, pos, ang = sim.bodies, sim.state.positions, sim.state.angles
    wv = world_vertices(bodies.local_vertices, bodies.shape_nv, bodies.shape, pos, ang)
    rot = np.degrees(ang - sim.scene.particles.angles)
    lim = max(1.0, float(np.percentile(np.abs(rot), 95)))
    draw_particles(a, wv, bodies.shape_nv[bodies.shape], rot, vmin=-lim, vmax=lim,
                   label="rotation since pouring (deg)")
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    m = 0.05 * float(np.max(hi - lo))
    draw_walls(a, sim.walls.point, sim.walls.normal, (lo[0] - m, lo[1] - m, hi[0] + m, hi[1] + m))
    a.set_title(f"{sim.n} pentagons after {sim.time:.2f} s")
    a.set_xlabel("x (m)")
    a.set_ylabel("y (m)")
    t = np.array([r["time"] for r in records])
    for key in ("kinetic", "elastic", "friction_loss", "viscous_loss", "balance_error"):
        b.plot(t, [abs(r[key]) for r in records], label=key.replace("_", " "))
    b.set_yscale("log")
    b.set_xlabel("time (s)")
    b.set_ylabel("energy (J/m)")
    b.legend()
    b.set_title("energy bookkeeping (|balance error| shown)")
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=130)
    tmp.replace(path)
    plt.close(fig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="deposit")
def main(cfg) -> None:
    cfg = OmegaConf.to_object(cfg)
    out = Path(HydraConfig.get().runtime.output_dir)
    sim = build(cfg)
    records = []

    def record(s):
        records.append(dict(time=s.time, step=s.step, **s.energy()))

    record(sim)
    n_steps = int(round(cfg.seconds / sim.dt))
    t0 = time.perf_counter()
    sim.run(n_steps, triggers=[Trigger(cfg.output_every, record)],
            checkpoint=out / "checkpoint.npz", checkpoint_every=20 * cfg.output_every)
    wall = time.perf_counter() - t0
    with open(out / "energy.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(records[0]))
        w.writeheader()
        w.writerows(records)
    figure(sim, records, out / "deposit.png")
    e = sim.energy()
    weight = float(sim.bodies.mass.sum()) * 9.81
    print(f"deposit: {sim.n} particles, {n_steps} steps of {sim.dt:.3g} s in {wall:.1f} s "
          f"({sim.n * n_steps / wall / 1e6:.2f} M particle-steps/s); kinetic/elastic "
          f"{e['kinetic'] / max(e['elastic'], 1e-300):.2e}; floor/weight "
          f"{-sim.wall_force('bottom')[1] / weight:.4f}; outputs in {out}")


if __name__ == "__main__":
    main()
