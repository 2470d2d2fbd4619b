"""Bitwise reference trajectories: engine speed work must not change a single bit.

``speed_reference.npz`` was written by ``python tests/engine/test_speed_reference.py``
from the engine as it was before the speed work of issue 9 (main at 5e8d5b3), and
written again on 2026-12-24 when the membrane's end strips got their loads (the pile's
arrays unchanged, the biaxial scene's moved). Two
scenes: a frictional, damped pile with gravity, a servo wall and a polygon (segment)
wall, and the biaxial test of the shipped specimen (membrane, moving platens). Both
are stepped with the serial and with the parallel kernels; every state array must
equal the stored one exactly. A change that must alter bits regenerates the file
and says why in its commit.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = Path(__file__).with_name("data") / "speed_reference.npz"
PILE_STEPS = 400
BIAXIAL_STEPS = 300


def pile_state(parallel):
    from dembench.engine import (ContactDamping, ContactFriction, ContactLaw, Gravity,
                                 Scene, SegmentWall, Simulation, WallServo)
    from dembench.packing import lattice_box
    # rows of 20, the last one half full: room for a segment wall in the top right corner
    particles, walls = lattice_box(390, 0.01, spacing=0.99, width=20, size_spread=0.3,
                                   seed=3, speed=0.4)
    x1 = walls[1].point[0]
    y1 = walls[2].point[1]
    ramp = SegmentWall((x1, y1 - 0.03), (x1 - 0.03, y1), 0.02, name="ramp")
    effects = [Gravity(), ContactFriction(0.4), ContactDamping(0.3),
               WallServo("right", 2e3, 1e-4, 0.05)]
    sim = Simulation(Scene(particles, ContactLaw(1e7), walls + [ramp], effects),
                     parallel=parallel)
    sim.run(PILE_STEPS, progress=False)
    return sim


def biaxial_state(parallel):
    from dembench.loading import BiaxialTest
    from dembench.presets import BIAXIAL_BEFORE_PRESETS
    from dembench.specimen import Specimen
    # BiaxialTest's defaults when the reference was made (they are now the main job's:
    # dembench.presets)
    test = BiaxialTest(Specimen.load(ROOT / "data" / "specimen_1500_delta0.nc"),
                       stiffness_ratio=0.5, restitution=0.5, ramp_strain=2e-3,
                       parallel=parallel, **BIAXIAL_BEFORE_PRESETS)
    test.run(BIAXIAL_STEPS)
    return test.sim


def arrays(sim):
    e, st = sim.energy(), sim.state
    out = dict(pos=st.positions, ang=st.angles, vel=st.velocities, spin=st.spins, force=st.forces,
               torque=st.torques, wall_point=sim.walls.point, wall_load=sim.walls.load,
               xi=sim.neighbours.history, wall_xi=sim.neighbours.wall_history,
               energy=np.array([e[k] for k in sorted(e)]),
               n_rebuilds=np.array(sim.neighbours.n_rebuilds))
    membrane = sim.effect("MembranePressure")
    if membrane is not None:
        out["membrane_load"] = membrane.load
    return out


CASES = {"pile": pile_state, "biaxial": biaxial_state}


@pytest.mark.parametrize("parallel", [False, True], ids=["serial", "parallel"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_trajectory_is_bitwise_the_reference(case, parallel):
    ref = np.load(REFERENCE)
    got = arrays(CASES[case](parallel))
    assert sorted(got) == sorted(k.split(".", 1)[1] for k in ref.files
                                 if k.startswith(case + "."))
    for k, v in got.items():
        stored = ref[f"{case}.{k}"]
        assert stored.shape == np.shape(v), k
        assert np.array_equal(stored, v), (
            f"{case}.{k}: max |difference| {np.max(np.abs(stored - v)):.3g}")


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    out = {f"{c}.{k}": np.asarray(v) for c, f in CASES.items()
           for k, v in arrays(f(False)).items()}
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **out)
    print(f"wrote {REFERENCE}: {len(out)} arrays")
