"""A membrane run resumed after the platens moved: the chain keeps the bins it started with."""
from pathlib import Path

import numpy as np

from dembench.engine import Simulation
from dembench.loading import BiaxialTest
from dembench.specimen import Specimen

SPECIMEN = Path(__file__).resolve().parents[1] / "data" / "specimen_200.nc"


def test_resume_after_the_platens_moved_by_bins_continues_bitwise(tmp_path):
    test = BiaxialTest(Specimen.load(SPECIMEN), parallel=False)
    sim = test.sim
    membrane = sim.effect("MembranePressure")
    test.run(30, progress=False)
    # lift the top platen by 3.5 bins (it leaves the specimen: no contact to disturb), so that
    # the gap at the checkpoint gives another bin count than the one the membrane started with
    top = sim.walls.index("top")
    bin_size = 0.5 * float(np.mean(sim.bodies.size))
    sim.walls.point[top, 1] += 3.5 * bin_size
    bins = membrane.bins
    assert int(np.ceil((sim.walls.point[top, 1] - sim.walls.point[sim.walls.index("bottom"), 1])
                       / bin_size)) != bins
    sim.save_checkpoint(tmp_path / "c.npz")
    resumed = Simulation.from_checkpoint(tmp_path / "c.npz")
    assert resumed.effect("MembranePressure").bins == bins
    sim.run(40, progress=False)
    resumed.run(40, progress=False)
    for name in ("positions", "angles", "velocities", "spins"):
        assert np.array_equal(getattr(sim.state, name), getattr(resumed.state, name)), name
    assert np.array_equal(membrane.chain, resumed.effect("MembranePressure").chain)
