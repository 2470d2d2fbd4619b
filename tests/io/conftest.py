import os
import sys

import pytest

# The BiaxialTest stand-in lives beside the experiment tests.
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "experiments"))


@pytest.fixture(scope="session")
def standin_frames():
    """(static, [frame, ...]) of a small stand-in biaxial test, 4 frames 60 steps apart."""
    from biaxial_standin import StandinBiaxialTest

    test = StandinBiaxialTest.build(30)
    frames = [test.frame()]
    for _ in range(3):
        test.run(60)
        frames.append(test.frame())
    return test.static(), frames
