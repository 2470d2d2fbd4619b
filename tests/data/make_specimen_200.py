"""Make the 200-pentagon specimens of the tests (a few CPU minutes each).

    python tests/data/make_specimen_200.py [seed ...]      (default: 0 1 2)

200 pentagons pluviated with horizontal bedding, trimmed to H/W = 2.2 and consolidated
to 100 kPa with friction 0.03: dembench.specimen.fabricate(200, seed=k) with the
defaults of the shipped 1500-pentagon specimen, so that its particles touch.
Seed 0 is tests/data/specimen_200.nc (the experiment tests); seeds 1 and 2 are
specimen_200_seed<k>.nc, the independent specimens of the quick accuracy study.
"""

import sys
import time
from pathlib import Path

from dembench.specimen import fabricate

if __name__ == "__main__":
    for seed in map(int, sys.argv[1:] or ["0", "1", "2"]):
        t0 = time.perf_counter()
        # the criterion these files were made with (consolidation counted the rattlers)
        specimen = fabricate(200, seed=seed, progress=False, rattlers="included")
        specimen.attrs["fabrication_wall_time_s"] = time.perf_counter() - t0
        name = "specimen_200.nc" if seed == 0 else f"specimen_200_seed{seed}.nc"
        out = Path(__file__).with_name(name)
        specimen.save(out)
        print(f"{out}: {specimen.n} particles, e = {specimen.void_ratio:.4f}, "
              f"{time.perf_counter() - t0:.0f} s")
