"""Bitwise reference trajectories: the engine's results may not change by a single bit.

The reference (``reference/trajectories.npz``, plus a checkpoint written by the
engine before its redesign) was produced by this file's ``write()`` at commit
5e8d5b3, before the engine was split into parts. The scenes cover what the
experiments use:

* ``biaxial_membrane``: the shipped 1500-pentagon specimen in ``BiaxialTest``
  (platens ramped from rest, friction, platen friction, contact damping,
  membrane pressure), 400 steps at a raised inertial number so that things move;
* ``biaxial_walls``: the same with rigid servo side walls and local damping;
* ``wedge``: the stability suite's corner case (gravity, friction, damping, a
  servo-driven ``SegmentWall`` platen);
* ``servo_packing``: a lattice compressed by two servo walls whose targets follow
  the box, with local damping and the time step reset from the critical step
  every 10 steps (the stability suite's ``FollowCritical``);
* ``wedge_resumed``: the wedge resumed from the stored checkpoint of step 600,
  which must continue to the same bits as the unbroken run.

``servo_packing``'s entries were made again on 2026-12-23, and only they: its time
step follows the network bound, whose eigenvalues came from LAPACK's ``eigvalsh``,
which differs in the last bits between an AVX-512 and an AVX2 machine (the test
failed from step 550 on the latter). They now come from a Jacobi kernel of IEEE
operations (``kernels.largest_scaled_eigenvalues``); the other scenes' bits did not
change. ``biaxial_membrane``'s entries were made again on 2026-12-24, and only they, when
the membrane's end strips got their loads (``kernels.membrane_loads``).

Every 50 steps a SHA-256 digest of the state is compared; at the end the full
arrays are compared with ``np.array_equal`` (and their largest difference is
reported on failure). Regenerate only deliberately:
``python tests/engine/test_reference.py --write``.
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numpy as np
import pytest

from dembench.engine import (ContactDamping, ContactFriction, ContactLaw, Gravity, LineWall,
                             LocalDamping, Particles, Scene, SegmentWall, Simulation, WallServo)
from dembench.loading import BiaxialTest
from dembench.packing import lattice_box
from dembench.presets import BIAXIAL_BEFORE_PRESETS
from dembench.specimen import Specimen

HERE = Path(__file__).resolve().parent
REFERENCE = HERE / "reference" / "trajectories.npz"
WEDGE_CHECKPOINT = HERE / "reference" / "wedge_step600.npz"
SPECIMEN = HERE.parents[1] / "data" / "specimen_1500_delta0.nc"
BLOCK = 50
UNSTORED = ("contacts", "tangential_history")
SIZE, KN, DENSITY = 0.01, 1e7, 2650.0


# --------------------------------------------------------------------------- what is compared

def snapshot(sim) -> dict:
    """Every array the comparison looks at (read through the public API)."""
    st = sim.state
    out = dict(positions=st.positions, angles=st.angles, velocities=st.velocities,
               spins=st.spins, forces=st.forces, torques=st.torques,
               time=np.array([st.time]), step=np.array([st.step]), dt=np.array([sim.dt]),
               tangential_history=sim.neighbours.history,
               wall_tangential_history=sim.neighbours.wall_history,
               wall_points=sim.walls.point, wall_velocities=sim.walls.velocity,
               wall_loads=sim.walls.load)
    e = sim.energy()
    out["energy"] = np.array([e[k] for k in sorted(e)])
    membrane = sim.effect("MembranePressure")
    if membrane is not None:
        out["membrane_loads"] = membrane.load
    c = sim.contacts()
    out["contacts"] = np.concatenate([c[k].ravel().astype(np.float64) for k in sorted(c)])
    return {k: np.ascontiguousarray(v) for k, v in out.items()}


def digest(snap: dict) -> str:
    """SHA-256 of the snapshot; the wall velocities (the next step's, which an old
    engine updated only between run() calls) are left to the final comparison."""
    h = hashlib.sha256()
    for k in sorted(set(snap) - {"wall_velocities"}):
        h.update(k.encode())
        h.update(snap[k].tobytes())
    return h.hexdigest()


# --------------------------------------------------------------------------- the scenes

def biaxial(lateral):
    spec = Specimen.load(SPECIMEN)
    kw = dict(local_damping=0.3) if lateral == "walls" else {}
    # BiaxialTest's defaults when the reference was made, given: its defaults are now the main
    # job's (dembench.presets)
    bt = BiaxialTest(spec, sigma3=1e5, ramp_strain=1e-3, restitution=0.5, lateral=lateral,
                     parallel=False, stiffness_ratio=0.5,
                     **dict(BIAXIAL_BEFORE_PRESETS, inertial_number=0.02), **kw)
    assert 100 < bt.ramp_steps < 350, bt.ramp_steps     # the ramp ends inside the run
    return bt.run, bt.sim


def wedge_simulation(parallel=False):
    particles, _ = lattice_box(18, SIZE, spacing=1.05, width=5, size_spread=0.2, seed=21)
    pos = particles.positions
    gap = 0.4 * SIZE
    rmax = float(particles.shapes.circumradius.max())
    width = float(np.ptp(pos[:, 0])) + 2.0 * rmax + 0.1 * SIZE
    shift = [0.5 * width - 0.5 * (pos[:, 0].min() + pos[:, 0].max()),
             0.7 * SIZE - pos[:, 1].min()]
    y_platen = pos[:, 1].max() + shift[1] + 0.7 * SIZE
    p = Particles(particles.shapes, particles.shape_index, pos + shift, particles.angles,
                  density=DENSITY)
    walls = [LineWall((0.0, 0.0), (0.0, 1.0), name="floor"),
             LineWall((0.0, 0.0), (1.0, 0.0), name="left"),
             LineWall((width, 0.0), (-1.0, 0.0), name="right"),
             SegmentWall((width - gap, y_platen), (gap, y_platen), thickness=SIZE,
                         name="platen")]
    force = 1e4 * (width - 2.0 * gap)
    effects = [Gravity(), ContactFriction(0.3), ContactDamping(0.3)]
    dt = Simulation(Scene(p, ContactLaw(KN), walls, effects)).dt
    speed = 2e-4 * SIZE / dt
    return Simulation(Scene(p, ContactLaw(KN), walls,
                            effects + [WallServo("platen", force, speed / force, speed)]),
                      parallel=parallel)


def wedge():
    sim = wedge_simulation()
    return sim.run, sim


def wedge_resumed():
    sim = Simulation.from_checkpoint(WEDGE_CHECKPOINT)
    return sim.run, sim


def servo_packing():
    particles, walls = lattice_box(40, SIZE, spacing=1.0, size_spread=0.2, seed=4, speed=0.05)
    p = 1e4
    w0 = walls[1].point[0] - walls[3].point[0]
    h0 = walls[2].point[1] - walls[0].point[1]
    dt = Simulation(Scene(particles, ContactLaw(KN), walls, [])).dt
    speed = 2e-4 * SIZE / dt
    effects = [ContactFriction(0.3, 0.5), LocalDamping(0.7),
               WallServo("top", p * w0, speed / (p * w0), speed),
               WallServo("right", p * h0, speed / (p * h0), speed)]
    sim = Simulation(Scene(particles, ContactLaw(KN), walls, effects), parallel=False)

    def run(n):
        for _ in range(n):
            sim.run(1)
            if sim.step % 10 == 0:
                sim.set_time_step(0.8 * sim.critical_time_step())
            if sim.step % 100 == 0:
                q = sim.walls.point
                sim.set_servo_target("top", p * (q[1, 0] - q[3, 0]))
                sim.set_servo_target("right", p * (q[2, 1] - q[0, 1]))

    return run, sim


SCENES = {"biaxial_membrane": (lambda: biaxial("membrane"), 400),
          "biaxial_walls": (lambda: biaxial("walls"), 400),
          "wedge": (wedge, 1500),
          "servo_packing": (servo_packing, 1000),
          "wedge_resumed": (wedge_resumed, 900)}


def replay(name):
    """(digests every BLOCK steps, final snapshot) of one scene."""
    make, steps = SCENES[name]
    run, sim = make()
    digests = [digest(snapshot(sim))]
    for _ in range(steps // BLOCK):
        run(BLOCK)
        digests.append(digest(snapshot(sim)))
    return digests, snapshot(sim)


# --------------------------------------------------------------------------- the test

@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.heavy)
                                  if n == "biaxial_membrane" else n for n in SCENES])
def test_trajectory_is_bitwise_the_reference(name, reference):
    digests, final = replay(name)
    expected = [str(d) for d in reference[f"{name}/digests"]]
    assert len(digests) == len(expected)
    keys = sorted(k.split("/", 2)[2] for k in reference if k.startswith(f"{name}/final/"))
    assert set(keys) <= set(final)
    differing = []
    for k in keys:
        ref = reference[f"{name}/final/{k}"]
        if not (final[k].shape == ref.shape and np.array_equal(final[k], ref)):
            worst = (float(np.max(np.abs(final[k] - ref))) if final[k].shape == ref.shape
                     else f"shape {final[k].shape} vs {ref.shape}")
            differing.append(f"{k}: max |diff| {worst}")
    first = next((b for b, (d, e) in enumerate(zip(digests, expected)) if d != e), None)
    assert not differing and first is None, (
        f"{name}: first differing block at step {None if first is None else first * BLOCK}; "
        + "; ".join(differing))


def test_the_resumed_wedge_continues_the_unbroken_one(reference):
    """The stored checkpoint (step 600) was taken from the run ``wedge`` records.

    Right at the resume the contact forces and wall loads differ: the checkpoint
    keeps the particle forces but not the per-contact ones, which are evaluated
    again at the end-of-step velocities (the run evaluated them at half-step
    velocities). From the next step on the two runs are the same bit for bit.
    """
    a = reference["wedge/digests"][600 // BLOCK + 1:]
    b = reference["wedge_resumed/digests"][1: len(a) + 1]
    assert len(a) == 18 and [str(x) for x in a] == [str(x) for x in b]


def write():
    sim = wedge_simulation()
    sim.run(600)
    WEDGE_CHECKPOINT.parent.mkdir(exist_ok=True)
    sim.save_checkpoint(WEDGE_CHECKPOINT)
    out = {}
    for name in SCENES:
        digests, final = replay(name)
        out[f"{name}/digests"] = np.array(digests)
        # the digests cover the contact list and the history; stored in full they
        # would make the file large
        out.update({f"{name}/final/{k}": v for k, v in final.items()
                    if k not in UNSTORED})
        print(name, len(digests), "digests", file=sys.stderr)
    np.savez_compressed(REFERENCE, **out)


if __name__ == "__main__":
    if sys.argv[1:] == ["--write"]:
        write()
    else:
        sys.exit("usage: python tests/engine/test_reference.py --write")
