"""Bad inputs raise MeasureError naming the offending parameter."""

import numpy as np
import pytest

import dembench.measure as dm

x = np.random.default_rng(0).uniform(size=(30, 2))
v = np.zeros((30, 2))
tri = np.array([[0, 1, 2]])

CASES = [
    (lambda: dm.velocity_gradient(x[:, :1], v, tri), "positions"),
    (lambda: dm.velocity_gradient(x, v[:5], tri), "velocities"),
    (lambda: dm.velocity_gradient(x, v, np.array([[0, 1, 99]])), "triangles"),
    (lambda: dm.velocity_gradient(x, v, np.array([[0.5, 1, 2]])), "triangles"),
    (lambda: dm.velocity_gradient(np.where(x > 0.5, np.nan, x), v, tri), "positions"),
    (lambda: dm.delaunay_triangles(x, min_angle=75.0), "min_angle"),
    (lambda: dm.filter_triangles(x, tri, max_condition=0.5), "max_condition"),
    (lambda: dm.least_squares_gradient(x, v, radius=-1.0), "radius"),
    (lambda: dm.least_squares_gradient(x, v, radius=1.0, min_neighbours=2), "min_neighbours"),
    (lambda: dm.finite_difference_velocities(np.zeros((1, 30, 2)), [0.0]), "positions"),
    (lambda: dm.finite_difference_velocities(np.zeros((3, 30, 2)), [0.0, 1.0, 1.0]), "times"),
    (lambda: dm.finite_difference_velocities(np.zeros((3, 30, 2)), [0.0, 1.0, 2.0], "upwind"), "scheme"),
    (lambda: dm.decompose(np.zeros((3, 3))), "L"),
    (lambda: dm.painted_grid(x, x, spacing=0.0), "spacing"),
    (lambda: dm.painted_grid(x, x, spacing=0.1, bounds=(1, 1, 0, 0)), "bounds"),
    (lambda: dm.BandDetector(max_bands=0), "max_bands"),
    (lambda: dm.BandDetector(threshold="auto"), "threshold"),
    (lambda: dm.BandDetector(angle_step=10.0), "angle_step"),
    (lambda: dm.BandDetector(friction_angle=30.0), "friction_angle"),
    (lambda: dm.BandDetector().compute(x[:5], np.ones(5)), "points"),
    (lambda: dm.BandDetector().compute(x, np.ones(3)), "values"),
    (lambda: dm.inclination_estimates(95.0, 0.0), "friction_angle"),
    (lambda: dm.inclination_estimates(30.0, -90.0), "dilatancy_angle"),
    (lambda: dm.points_in_polygon(x, x[:2]), "polygon"),
    (lambda: dm.contact_fabric(np.ones((4, 2))), "contact_normal"),
    (lambda: dm.love_weber_stress([0], [1], [[1.0, 0.0]], x, area=0.0), "area"),
    (lambda: dm.coordination_number([0], [1], np.ones(30)), "select"),
    (lambda: dm.sized_triangles(x, 2.0, 0.1, snap_tolerance=1.5), "snap_tolerance"),
    (lambda: dm.max_shear_segments(x, np.zeros((2, 2, 2)), tri), "L"),
]


@pytest.mark.parametrize("call, name", CASES, ids=[f"{i}-{n}" for i, (_, n) in enumerate(CASES)])
def test_error_names_the_parameter(call, name):
    with pytest.raises(dm.MeasureError) as info:
        call()
    assert str(info.value).startswith(name), str(info.value)


def test_range_errors_state_the_allowed_range():
    with pytest.raises(dm.MeasureError, match=r"min_angle = 75.0: allowed range \[0, 60\)"):
        dm.delaunay_triangles(x, min_angle=75.0)
