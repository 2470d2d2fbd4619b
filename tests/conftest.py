import os

import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def pytest_configure(config):
    os.environ.setdefault("MPLBACKEND", "Agg")
