"""A trajectory writer killed (SIGKILL) at random moments leaves every synced frame readable.

Slow (about 4 s per kill): ``pytest -m slow tests/io/test_crash_safety.py``. It is what
showed that compressed ragged chunks (rewritten whole at every append) get corrupted.
"""

import dataclasses
import random
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from dembench.frame import Frame
from dembench.io import TrajectoryWriter, open_trajectory, read_frame, sizes

N = 2000

WRITER = textwrap.dedent("""
    import sys
    sys.path.insert(0, {here!r})
    from test_crash_safety import frame, STATIC
    from dembench.io import TrajectoryWriter
    w = TrajectoryWriter.create(sys.argv[1], STATIC, overwrite=True)
    k = 0
    while True:
        w.append(frame(k))
        k += 1
""")

STATIC = dict(shape_index=np.zeros(N, int), local_vertices=np.ones((1, 5, 2)),
              n_vertices=np.array([5]), shape_area=np.ones(1))


def frame(k):
    rng = np.random.default_rng(k)
    c = 4000 + 37 * (k % 11)
    return Frame(step=k, time=float(k), positions=rng.normal(size=(N, 2)),
                 angles=rng.normal(size=N), velocities=rng.normal(size=(N, 2)),
                 spins=rng.normal(size=N), contact_i=rng.integers(0, N, c),
                 contact_j=rng.integers(0, N, c), contact_point=rng.normal(size=(c, 2)),
                 contact_normal=rng.normal(size=(c, 2)), contact_force=rng.normal(size=(c, 2)),
                 contact_overlap=rng.normal(size=c), boundary=rng.normal(size=(50 + k % 7, 2)))


@pytest.mark.slow
@pytest.mark.parametrize("attempt", range(8))
def test_random_kill_leaves_synced_frames_intact(tmp_path, attempt):
    import os

    path = tmp_path / "t.nc"
    code = WRITER.format(here=os.path.dirname(os.path.abspath(__file__)))
    proc = subprocess.Popen([sys.executable, "-c", code, str(path)])
    deadline = time.time() + 120            # the writer's imports are slow on a loaded machine
    while time.time() < deadline and proc.poll() is None:
        if path.exists() and path.stat().st_size > 2 << 20:    # a few frames in
            break
        time.sleep(0.05)
    time.sleep(1.5 * random.random())
    proc.kill()
    proc.wait()
    n = sizes(path)["frame"]
    assert n > 0
    with open_trajectory(path) as ds:
        for k in range(n):
            got, want = read_frame(ds, k), frame(k)
            for field in dataclasses.fields(want):
                np.testing.assert_equal(getattr(got, field.name), getattr(want, field.name),
                                        err_msg=f"frame {k} {field.name}")
    with TrajectoryWriter.reopen(path, n - 1) as w:
        w.append(frame(n - 1))
    with open_trajectory(path) as ds:
        assert ds.sizes["frame"] == n
        np.testing.assert_array_equal(read_frame(ds, -1).contact_force,
                                      frame(n - 1).contact_force)
