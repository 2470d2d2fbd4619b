"""Set-up of the experiment tests: experiments/ importable, the 200-pentagon specimen (small_runs)."""

import os
import sys

import pytest

HERE = os.path.dirname(__file__)
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "..", "experiments"))

from small_runs import SPECIMEN_200  # noqa: E402


@pytest.fixture(scope="session")
def specimen_200():
    from dembench.specimen import Specimen

    return Specimen.load(SPECIMEN_200)
