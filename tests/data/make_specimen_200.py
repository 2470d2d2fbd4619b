"""Make tests/data/specimen_200.nc, the specimen of the experiment tests (a few CPU minutes).

    python tests/data/make_specimen_200.py

200 pentagons pluviated with horizontal bedding, trimmed to H/W = 2.2 and consolidated
to 100 kPa with friction 0.03: dembench.specimen.fabricate(200, seed=0) with the
defaults of the shipped 1500-pentagon specimen, so that its particles touch.
"""

import time
from pathlib import Path

from dembench.specimen import fabricate

if __name__ == "__main__":
    t0 = time.perf_counter()
    specimen = fabricate(200, seed=0, progress=False)
    specimen.attrs["fabrication_wall_time_s"] = time.perf_counter() - t0
    out = Path(__file__).with_name("specimen_200.nc")
    specimen.save(out)
    print(f"{out}: {specimen.n} particles, e = {specimen.void_ratio:.4f}, "
          f"{time.perf_counter() - t0:.0f} s")
