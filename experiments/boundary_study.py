#!/usr/bin/env python
"""Who carries the specimen's lateral stress: the membrane, the platens' friction, inertia.

    python experiments/boundary_study.py                     # rough and smooth platens, to 8 % (~3 min)
    python experiments/boundary_study.py --strain 0.03 --frames 20

The shipped specimen (data/specimen_1500_delta0.nc) is sheared by ``BiaxialTest`` twice,
with the platen friction tan 10 deg and with frictionless platens, at the settings the
study's table in docs/experiments.md was made with (``SETTINGS``: BiaxialTest's defaults on
2026-12-21, before they became the main job's). At every frame the lateral (xx) average
stress is split, over sigma3:

* ``membrane``: the virial of the membrane's loads alone, (1/A) sum x f over its point loads:
  what the membrane holds (sigma3 for any outline closed by horizontal platens);
* ``platens``: the virial of the platen contacts, the lateral load the platens' friction adds;
* ``average``: the average stress of all forces on the particles (Love-Weber with the
  membrane and platen loads), which differs from the two together by the particles' inertia;
* ``contacts``: Love-Weber of the particle-particle contacts alone (global.nc's
  ``sigma3_love_weber``), short by the half-particle layer along the outline.

It prints, per case and quantity, the mean of (value - reference) and its RMS over the frames
after the first (reference sigma3, or 0 for the platens' share).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from dembench.presets import BIAXIAL_BEFORE_PRESETS  # noqa: E402

QUANTITIES = ("membrane", "platens", "average", "contacts")
#: the settings of the recorded study (BiaxialTest's defaults then)
SETTINGS = BIAXIAL_BEFORE_PRESETS


def lateral_split(test) -> dict:
    """The xx components of the four stresses of one frame of ``test`` (a BiaxialTest), over sigma3."""
    sim = test.sim
    c = sim.contacts()
    area = test.specimen_area()
    pair = c["contact_j"] >= 0
    wall = ~pair
    platens = np.einsum("ci,cj->ij", c["contact_force"][wall], c["contact_point"][wall]) / area
    i, j = c["contact_i"][pair], c["contact_j"][pair]
    pos = sim.state.positions
    contacts = np.einsum("ci,cj->ij", c["contact_force"][pair], pos[j] - pos[i]) / area
    values = dict(membrane=test.membrane_stress_tensor(), platens=platens,
                  average=test.love_weber_stress(), contacts=contacts)
    return {k: float(v[0, 0]) / test.sigma3 for k, v in values.items()}


def run_case(specimen, platen_friction: float, strain: float, frames: int) -> dict:
    """(frames - 1,) arrays of each quantity's deviation from its reference, over sigma3."""
    from dembench.loading import BiaxialTest

    test = BiaxialTest(specimen, parallel=False,
                       **dict(SETTINGS, platen_friction=platen_friction))
    per_frame = max(1, test.steps_for_strain(strain) // frames)
    rows = []
    for _ in range(frames):
        test.run(per_frame)
        rows.append(lateral_split(test))
    return {k: np.array([r[k] for r in rows[1:]]) - (0.0 if k == "platens" else 1.0)
            for k in QUANTITIES}


def main(argv=None):
    from dembench.specimen import Specimen

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--strain", type=float, default=0.08, help="axial strain to shear to")
    ap.add_argument("--frames", type=int, default=60, help="frames over the test")
    args = ap.parse_args(argv)
    specimen = Specimen.load(ROOT / "data" / "specimen_1500_delta0.nc")
    print(f"lateral stress / sigma3 over {args.frames - 1} frames to {args.strain:.0%}, "
          "shipped specimen, I = 1e-3, no density scaling, 0.35 x critical step\n")
    print("| platens | quantity | mean deviation | RMS deviation |\n|---|---|---:|---:|")
    for label, mu in (("rough (tan 10 deg)", float(np.tan(np.radians(10)))), ("smooth", 0.0)):
        dev = run_case(specimen, mu, args.strain, args.frames)
        for k in QUANTITIES:
            print(f"| {label} | {k} | {dev[k].mean():+.2%} | {np.sqrt(np.mean(dev[k] ** 2)):.2%} |")


if __name__ == "__main__":
    main()
