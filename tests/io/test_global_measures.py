"""Global measures against hand-computed values on a two-particle column, and invariants."""

from dataclasses import replace

import numpy as np
import pytest

from dembench.frame import Frame
from dembench.io import TrajectoryWriter, open_trajectory, read_frame, read_static
from dembench.measure import MeasureError
from dembench.measure.global_measures import UNITS, Reference, global_measures

D = 1e-3          # side of the square particles, m
F = 30.0          # contact force, N/m
RHO = 2000.0


def _column():
    """Two squares stacked between a bottom (wall 0) and a top (wall 1) platen, at rest."""
    sq = 0.5 * D * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)
    static = dict(shape_index=np.array([0, 0]), local_vertices=sq[None], n_vertices=np.array([4]),
                  shape_area=np.array([D * D]), density=np.full(2, RHO),
                  initial_position=np.array([[0, 0.5 * D], [0, 1.5 * D]]),
                  initial_angle=np.zeros(2))
    frame = Frame(
        step=0, time=0.0, positions=static["initial_position"].copy(), angles=np.zeros(2),
        velocities=np.zeros((2, 2)), spins=np.zeros(2),
        # pair (0, 1): 0 pushes 1 up; walls: particle 0 pushes the floor down, 1 the top up
        contact_i=np.array([0, 0, 1]), contact_j=np.array([1, -1, -2]),
        contact_point=np.array([[0, D], [0, 0], [0, 2 * D]]),
        contact_normal=np.array([[0, 1.0], [0, -1.0], [0, 1.0]]),
        contact_force=np.array([[0, F], [0, -F], [0, F]]),
        contact_overlap=np.array([0.01 * D * D, 0.0, 0.0]),
        boundary=np.array([[-0.5 * D, 0], [0.5 * D, 0], [0.5 * D, 2 * D], [-0.5 * D, 2 * D]]),
        sigma1_boundary=F / D, sigma3_boundary=0.25 * F / D)
    return static, frame


def test_units_table_covers_every_measure():
    static, frame = _column()
    m = global_measures(frame, static, Reference.from_frame(frame, static))
    assert set(m) == set(UNITS)
    assert all(isinstance(v, float) for v in m.values())
    assert all(len(spec) == 2 and spec[0] for spec in UNITS.values())


def test_love_weber_on_two_particles_against_the_boundary_stress():
    static, frame = _column()
    m = global_measures(frame, static, Reference.from_frame(frame, static))
    area = 2 * D * D
    assert m["specimen_area"] == pytest.approx(area)
    # centroid-to-centroid branch (0, D): sigma_yy = F D / A = F / (2 D), half the platen stress
    assert m["sigma1_love_weber"] == pytest.approx(F * D / area)
    assert m["sigma1_agreement"] == pytest.approx(-0.5)
    assert m["sigma3_love_weber"] == pytest.approx(0.0, abs=1e-9)
    # with the wall contacts (branches of D/2 to the platens) it is the platen stress
    assert m["sigma1_love_weber_walls"] == pytest.approx(F / D)
    assert m["sigma1_agreement_walls"] == pytest.approx(0.0, abs=1e-12)
    assert np.isnan(m["sigma1_love_weber_all"])
    full = global_measures(replace(frame, love_weber_stress=[[0.2 * F / D, 0], [0, 1.1 * F / D]]),
                           static, Reference.from_frame(frame, static))
    assert full["sigma1_agreement_all"] == pytest.approx(0.1)
    assert full["sigma3_agreement_all"] == pytest.approx(-0.2)
    assert m["stress_ratio"] == pytest.approx(4.0)
    assert m["mean_stress"] == pytest.approx(0.625 * F / D)
    assert m["deviatoric_stress"] == pytest.approx(0.375 * F / D)


def test_void_ratio_coordination_fabric_on_two_particles():
    static, frame = _column()
    m = global_measures(frame, static, Reference.from_frame(frame, static))
    vs = 2 * D * D - 0.01 * D * D
    assert m["solid_area"] == pytest.approx(vs)
    assert m["void_ratio_direct"] == pytest.approx((2 * D * D - vs) / vs)
    assert m["void_ratio_eq3"] == pytest.approx(m["void_ratio_direct"])
    assert m["axial_strain"] == 0.0 and m["volumetric_strain"] == 0.0
    assert m["coordination_number"] == pytest.approx(1.0)
    assert m["n_contacts"] == 1 and m["n_wall_contacts"] == 2
    assert m["contact_anisotropy"] == pytest.approx(2.0)
    assert m["contact_anisotropy_direction"] == pytest.approx(np.pi / 2)
    assert np.isnan(m["orientation_anisotropy"])  # squares have no long axis


def test_interior_void_ratio_leaves_out_one_mean_diameter_along_the_outline():
    """One square in a square outline of side L: the interior is the square of side L - 2 d."""
    static, frame = _column()
    L = 10 * D
    frame = replace(frame, positions=np.array([[0.0, 5 * D], [0.0, 6 * D]]),
                 boundary=np.array([[-5 * D, 0], [5 * D, 0], [5 * D, L], [-5 * D, L]]))
    m = global_measures(frame, static, Reference.from_frame(frame, static))
    d = np.sqrt(4.0 / np.pi) * D                       # equivalent diameter of the squares
    solid = 2 * D * D - 0.01 * D * D                   # both inside, their lens once
    assert m["void_ratio_interior"] == pytest.approx(((L - 2 * d) ** 2 - solid) / solid, rel=1e-9)
    assert m["void_ratio"] == pytest.approx((L * L - solid) / solid, rel=1e-9)
    # a specimen narrower than two diameters has no interior
    static, frame = _column()
    assert np.isnan(global_measures(frame, static, Reference.from_frame(frame, static))["void_ratio_interior"])


def test_kinetic_energy_from_velocities_when_the_frame_has_no_energy():
    static, frame = _column()
    frame.velocities = np.array([[1.0, 0.0], [0.0, 0.0]])
    frame.spins = np.array([0.0, 2.0])
    m = global_measures(frame, static, Reference.from_frame(frame, static))
    mass, inertia = RHO * D * D, RHO * D ** 4 / 6.0
    assert m["kinetic_energy"] == pytest.approx(0.5 * mass + 0.5 * inertia * 4.0)
    assert np.isnan(m["energy_balance_error"])
    frame.energy = dict(kinetic=1.0, elastic=2.0, wall_work=4.0, boundary_work=-1.0,
                           balance_error=0.03)
    m = global_measures(frame, static, Reference.from_frame(frame, static))
    assert m["kinetic_energy"] == 1.0 and m["boundary_work"] == 3.0
    assert m["energy_balance_relative"] == pytest.approx(0.01)


def _rigid(frame, angle, shift):
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s], [s, c]])
    return replace(frame, positions=frame.positions @ R.T + shift,
                   contact_point=frame.contact_point @ R.T + shift,
                   boundary=frame.boundary @ R.T + shift,
                   contact_normal=frame.contact_normal @ R.T,
                   contact_force=frame.contact_force @ R.T, angles=frame.angles + angle)


def test_void_ratio_eq3_equals_direct_under_rigid_motion():
    static, frame = _column()
    ref = Reference.from_frame(frame, static)
    moved = _rigid(frame, 0.6, np.array([3e-3, -1e-3]))
    m = global_measures(moved, static, ref)
    assert m["volumetric_strain"] == pytest.approx(0.0, abs=1e-12)
    assert m["void_ratio_eq3"] == pytest.approx(ref.void_ratio, rel=1e-10)
    assert m["void_ratio_direct"] == pytest.approx(m["void_ratio_eq3"], rel=1e-10)
    assert m["mean_abs_rotation"] == pytest.approx(0.6)
    # the stress invariants do not change under a rotation
    m0 = global_measures(frame, static, ref)
    trace = m["sigma1_love_weber"] + m["sigma3_love_weber"]
    assert trace == pytest.approx(m0["sigma1_love_weber"] + m0["sigma3_love_weber"])
    shifted = global_measures(_rigid(frame, 0.0, np.array([1e-3, 5e-3])), static, ref)
    assert shifted["axial_strain"] == pytest.approx(0.0, abs=1e-12)
    assert global_measures(replace(frame, axial_strain=0.25), static, ref)["axial_strain"] == 0.25


def test_compression_strains_and_eq3():
    static, frame = _column()
    ref = Reference.from_frame(frame, static)
    squeezed = replace(frame, boundary=frame.boundary * np.array([1.0, 0.9]))
    m = global_measures(squeezed, static, ref)
    assert m["axial_strain"] == pytest.approx(0.1)
    assert m["volumetric_strain"] == pytest.approx(0.1)  # compression positive
    assert m["void_ratio_eq3"] == pytest.approx((1 + ref.void_ratio) * 0.9 - 1)
    assert m["void_ratio_direct"] == pytest.approx(m["void_ratio_eq3"])
    wide = replace(frame, boundary=frame.boundary * np.array([1.2, 1.0]))
    assert global_measures(wide, static, ref)["volumetric_strain"] == pytest.approx(-0.2)


def test_missing_frame_part_is_named():
    static, frame = _column()
    ref = Reference.from_frame(frame, static)
    frame.contact_force = None
    with pytest.raises(MeasureError, match="contact_force"):
        global_measures(frame, static, ref)


def test_standin_measures_from_file_equal_those_in_memory(tmp_path, standin_frames):
    static, frames = standin_frames
    ref = Reference.from_frame(frames[0], static)
    p = tmp_path / "t.nc"
    with TrajectoryWriter.create(p, static) as w:
        for f in frames:
            w.append(f)
    with open_trajectory(p) as ds:
        st = read_static(ds)
        for k, f in enumerate(frames):
            g = replace(read_frame(ds, k), sigma1_boundary=f.sigma1_boundary,
                        sigma3_boundary=f.sigma3_boundary, energy=f.energy)
            a = global_measures(f, static, ref)
            b = global_measures(g, st, ref)
            for key in a:
                if key.endswith("_loading") or key in ("inertial_number", "axial_strain"):
                    continue
                np.testing.assert_equal(a[key], b[key], err_msg=key)
    last = global_measures(frames[-1], static, ref)
    assert last["axial_strain"] > 0
    assert np.isfinite(last["sigma1_love_weber"]) and last["coordination_number"] > 0
