import numpy as np
import pytest

from dembench.geometry import ShapeTable, pentagon, regular_polygon
from dembench.measure import (MeasureError, contact_fabric, coordination_number, love_weber_stress,
                              orientation_fabric, rotation_statistics, shape_long_axes)


def test_contact_fabric_isotropic_and_aligned():
    th = np.linspace(0, np.pi, 180, endpoint=False)
    n = np.column_stack([np.cos(th), np.sin(th)])
    f = contact_fabric(n)
    np.testing.assert_allclose(f.tensor.values, 0.5 * np.eye(2), atol=1e-12)
    assert float(f.anisotropy) < 1e-12
    # E(theta) = (1 + a cos 2(theta - ta)) / 2pi sampled exactly -> anisotropy a, direction ta
    a, ta = 0.4, np.radians(30.0)
    th = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    w = 1 + a * np.cos(2 * (th - ta))
    f = contact_fabric(np.column_stack([np.cos(th), np.sin(th)]), weights=w)
    assert float(f.anisotropy) == pytest.approx(a, rel=1e-9)
    assert float(f.anisotropy_direction) == pytest.approx(ta, rel=1e-9)
    sel = np.zeros(th.size, dtype=bool)
    sel[0] = True
    f = contact_fabric(np.column_stack([np.cos(th), np.sin(th)]), select=sel)
    np.testing.assert_allclose(f.tensor.values, [[1, 0], [0, 0]])
    assert int(f["count"]) == 1 and float(f.anisotropy) == pytest.approx(2.0)


def test_shape_long_axes_and_orientation_fabric():
    rect = np.array([[-2.0, -0.5], [2.0, -0.5], [2.0, 0.5], [-2.0, 0.5]]) * 1e-3
    table = ShapeTable.from_polygons([rect, regular_polygon(5, 1e-3), pentagon(1e-3, aspect_ratio=1.6)])
    ax = shape_long_axes(table.local_vertices, table.n_vertices)
    assert ax.axis_angle.values[0] % np.pi == pytest.approx(0.0, abs=1e-12)
    assert ax.elongation.values[0] == pytest.approx(1 - (1.0 / 4.0) ** 2)
    assert ax.elongation.values[1] < 1e-9  # regular pentagon: isotropic inertia
    assert ax.axis_angle.values[2] % np.pi == pytest.approx(0.0, abs=1e-9)
    # all rectangles turned by 25 deg: the fabric's major direction is 25 deg
    n = 50
    ang = np.full(n, np.radians(25.0))
    si = np.array([0] * 40 + [1] * 10)
    of = orientation_fabric(ang, si, table.local_vertices, table.n_vertices)
    assert int(of["count"]) == 40 and of.attrs["n_isotropic"] == 10
    assert float(of.anisotropy) == pytest.approx(2.0)
    assert float(of.anisotropy_direction) == pytest.approx(np.radians(25.0))


def test_coordination_number():
    # 4 particles in a square ring plus one wall contact of particle 0
    ci = np.array([0, 1, 2, 3, 0])
    cj = np.array([1, 2, 3, 0, -1])
    sel = np.array([True, True, False, False, False])
    c = coordination_number(ci, cj, sel)
    assert float(c.coordination) == 2.0  # particles 0 and 1 have 2 particle contacts each
    assert float(coordination_number(ci, cj, sel, include_walls=True).coordination) == 2.5
    sel = np.ones(5, dtype=bool)  # particle 4 has no contacts: a rattler
    c = coordination_number(ci, cj, sel)
    assert float(c.coordination) == pytest.approx(8 / 5)
    assert float(c.mechanical_coordination) == 2.0 and int(c.n_rattlers) == 1


def test_love_weber_stress_of_a_loaded_lattice():
    """Square lattice, pitch b, compressive contact force f along x and g along y.

    Each particle owns area b^2 and one x-contact and one y-contact, so
    sigma_xx = f b / b^2 = f / b and sigma_yy = g / b (compression positive).
    """
    b, f, g = 1e-3, 3.0, 1.0
    i, j = np.meshgrid(np.arange(20), np.arange(20), indexing="ij")
    ids = (i * 20 + j).ravel()
    pos = np.column_stack([i.ravel() * b, j.ravel() * b])
    right = ids[(i < 19).ravel()]
    up = ids[(j < 19).ravel()]
    ci = np.concatenate([right, up])
    cj = np.concatenate([right + 20, up + 1])
    force = np.vstack([np.tile([f, 0.0], (right.size, 1)), np.tile([0.0, g], (up.size, 1))])
    area = right.size * b * b  # right.size == up.size == 380 pairs per direction
    s = love_weber_stress(ci, cj, force, pos, area)
    np.testing.assert_allclose(s.stress.values, [[f / b, 0], [0, g / b]], rtol=1e-12)
    assert float(s.stress_ratio) == pytest.approx(3.0)
    assert float(s.principal_angle) == pytest.approx(0.0)
    # wall contacts never enter
    s2 = love_weber_stress(np.append(ci, 0), np.append(cj, -1), np.vstack([force, [1e3, 1e3]]), pos, area)
    np.testing.assert_allclose(s2.stress.values, s.stress.values)


def test_rotation_statistics():
    r = np.array([-1.0, 0.0, 1.0, 2.0, 10.0])
    st = rotation_statistics(r, np.array([1, 1, 1, 1, 0], dtype=bool))
    assert float(st.rotation_mean) == pytest.approx(0.5)
    assert float(st.rotation_mean_abs) == pytest.approx(1.0)
    assert float(st.rotation_median) == pytest.approx(0.5)
    with pytest.raises(MeasureError, match="select"):
        rotation_statistics(r, np.ones(3, dtype=bool))
