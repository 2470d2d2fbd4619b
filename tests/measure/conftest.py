import numpy as np
import pytest

from dembench.measure import synthetic as sy


@pytest.fixture(scope="session")
def packing():
    """(shapes, positions, angles) of 2000 random pentagons, d ~ 1 mm."""
    return sy.pentagon_packing(2000, seed=3)


@pytest.fixture(scope="session")
def band_case():
    """A single band at 55 deg, 8 d wide, through the specimen centre, sheared to gamma = 1.5."""
    shapes, X, A = sy.pentagon_packing(2500, seed=11)
    d = shapes.mean_diameter
    centre = X.mean(axis=0) + np.array([0.7, -1.3]) * d
    angle = np.radians(55.0)
    width = 8.0 * d
    return dict(shapes=shapes, X=X, A=A, d=d, centre=centre, angle=angle, width=width,
                gamma=1.5, mean_rate=1.5 * width)
