"""Trajectory and series files: round trip, attributes and units, crash markers, resume."""

import dataclasses
import json

import netCDF4
import numpy as np
import pytest

import dembench
from dembench.frame import Frame
from dembench.io import (SeriesWriter, TrajectoryWriter, frames_through_step, open_series,
                         open_trajectory, read_frame, read_static, sizes)

N = 4


def _static():
    sq = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]) * 1e-3
    lv = np.zeros((2, 5, 2))
    lv[0, :4] = sq
    lv[1, :4] = 0.8 * sq
    return dict(shape_index=np.array([0, 1, 0, 1]), local_vertices=lv, n_vertices=np.array([4, 4]),
                shape_area=np.array([1e-6, 0.64e-6]), density=np.full(N, 2650.0),
                initial_position=np.arange(2 * N, dtype=float).reshape(N, 2) * 1e-3,
                initial_angle=np.zeros(N))


def _frame(k, n_contacts, rng):
    return Frame(step=100 * k, time=1e-3 * k, positions=rng.normal(size=(N, 2)),
                 angles=rng.normal(size=N), velocities=rng.normal(size=(N, 2)),
                 spins=rng.normal(size=N), contact_i=rng.integers(0, N, n_contacts),
                 contact_j=rng.integers(-2, N, n_contacts),
                 contact_point=rng.normal(size=(n_contacts, 2)),
                 contact_normal=rng.normal(size=(n_contacts, 2)),
                 contact_force=rng.normal(size=(n_contacts, 2)),
                 contact_overlap=rng.uniform(size=n_contacts),
                 boundary=rng.normal(size=(5 + k, 2)), sigma1_boundary=1.0)


def _write(path, counts, rng, **kw):
    frames = [_frame(k, c, rng) for k, c in enumerate(counts)]
    with TrajectoryWriter.create(path, _static(), **kw) as w:
        for f in frames:
            w.append(f)
    return frames


STORED = ("step", "time", "positions", "angles", "velocities", "spins", "contact_i", "contact_j",
          "contact_point", "contact_normal", "contact_force", "contact_overlap", "boundary")


def _same_frame(got, want):
    """The stored parts are equal; the loading's measures are not stored (None when read)."""
    for field in dataclasses.fields(Frame):
        if field.name in STORED:
            np.testing.assert_array_equal(getattr(got, field.name), getattr(want, field.name),
                                          err_msg=field.name)
        else:
            assert getattr(got, field.name) is None, field.name


def test_round_trip_frames_contacts_static(tmp_path, rng):
    p = tmp_path / "trajectory.nc"
    frames = _write(p, [3, 0, 7], rng, config="specimen:\n  n_particles: 4\n",
                    attrs={"experiment": "biaxial"})
    with open_trajectory(p) as ds:
        assert ds.sizes["frame"] == 3 and ds.sizes["contact"] == 10
        assert ds.sizes["particle"] == N and ds.sizes["xy"] == 2
        assert ds.attrs["config"].startswith("specimen:")
        assert ds.attrs["dembench_version"] == dembench.__version__
        assert ds.attrs["experiment"] == "biaxial"
        assert ds["contact_count"].attrs["sample_dimension"] == "contact"
        for k, f in enumerate(frames):
            _same_frame(read_frame(ds, k), f)
        assert read_frame(ds, 1).contact_i.shape == (0,)
        assert read_frame(ds, -1).contact_i.shape == (7,)
        assert read_frame(ds, -1).contact_i.dtype == np.int64
        light = read_frame(ds, 2, velocities=False, contacts=False)
        assert light.velocities is light.spins is light.contact_i is None
        np.testing.assert_array_equal(light.boundary, frames[2].boundary)
        with pytest.raises(IndexError, match="frame 3"):
            read_frame(ds, 3)
        st = read_static(ds)
        for key, v in _static().items():
            np.testing.assert_array_equal(st[key], v, err_msg=key)
        assert ds["contact_i"].dtype == np.int64
        assert list(ds["xy"].values) == ["x", "y"]


def test_every_variable_has_units_and_long_name_and_is_compressed(tmp_path, rng):
    p = tmp_path / "t.nc"
    _write(p, [2, 1], rng)
    with netCDF4.Dataset(p) as raw:
        for name, var in raw.variables.items():
            assert "units" in var.ncattrs() and "long_name" in var.ncattrs(), name
            per_particle = var.dimensions[:2] == ("frame", "particle")
            static = "frame" not in var.dimensions and "contact" not in var.dimensions \
                and "boundary_vertex" not in var.dimensions and name != "xy"
            if per_particle:
                assert var.chunking()[0] == 1, name    # one chunk per frame: written once
            # ragged rows share chunks across frames: compressed, an append would
            # rewrite synced frames, so they are stored plain
            assert var.filters()["zlib"] == (per_particle or static), name
    with open_trajectory(p) as ds:
        assert ds["position"].attrs["units"] == "m"
        assert ds["contact_force"].attrs["units"] == "N m-1"
        assert ds["spin"].attrs["units"] == "rad s-1"


def test_make_trajectory_has_the_written_files_layout_and_attributes(tmp_path, rng):
    from dembench.measure.trajectory import Shapes, make_trajectory

    p = tmp_path / "t.nc"
    frames = _write(p, [2, 0, 3], rng)
    st = _static()
    made = make_trajectory(Shapes(st["shape_index"], st["local_vertices"], st["n_vertices"],
                                  st["shape_area"]), frames)
    with open_trajectory(p) as ds:
        for name, var in made.variables.items():
            if name == "xy":
                continue
            assert name in ds.variables, name
            assert var.dims == ds[name].dims, name
            for key in ("units", "long_name", "sample_dimension"):
                assert var.attrs.get(key) == ds[name].attrs.get(key), (name, key)
            np.testing.assert_array_equal(var.values, ds[name].values, err_msg=name)


def test_mapping_config_is_stored_as_json(tmp_path, rng):
    p = tmp_path / "t.nc"
    _write(p, [1], rng, config={"loading": {"sigma3": 1e5}})
    with open_trajectory(p) as ds:
        assert json.loads(ds.attrs["config"]) == {"loading": {"sigma3": 1e5}}


def test_incomplete_frame_after_crash_is_ignored(tmp_path, rng):
    p = tmp_path / "t.nc"
    frames = _write(p, [2, 3], rng)
    # A crash after the contact rows and positions of frame 2 but before its markers.
    with netCDF4.Dataset(p, "r+") as raw:
        raw["contact_i"][5:9] = np.arange(4)
        raw["position"][2] = np.ones((N, 2))
    with open_trajectory(p) as ds:
        assert ds.sizes["frame"] == 2 and ds.sizes["contact"] == 5
        _same_frame(read_frame(ds, 1), frames[1])


def test_resume_overwrites_frames_beyond_the_checkpoint(tmp_path, rng):
    p = tmp_path / "t.nc"
    frames = _write(p, [3, 4, 5, 6, 2], rng)
    assert frames_through_step(p, 250) == 3  # steps 0, 100, 200
    w = TrajectoryWriter.reopen(p, 3)
    # Frames 3, 4 stop counting at once.
    assert sizes(p) == {"frame": 3, "contact": 12, "boundary_vertex": 5 + 6 + 7}
    new = [_frame(3, 1, rng), _frame(4, 9, rng)]
    for f in new:
        w.append(f)
    w.close()
    with open_trajectory(p) as ds:
        assert ds.sizes["frame"] == 5 and ds.sizes["contact"] == 3 + 4 + 5 + 1 + 9
        for k in range(3):
            _same_frame(read_frame(ds, k), frames[k])
        _same_frame(read_frame(ds, 3), new[0])
        _same_frame(read_frame(ds, 4), new[1])
    # Resume at a frame with fewer frames written afterwards: the stale tail is cut off.
    w = TrajectoryWriter.reopen(p, 1)
    w.append(frames[1])
    w.close()
    with open_trajectory(p) as ds:
        assert ds.sizes["frame"] == 2 and ds.sizes["contact"] == 7
        _same_frame(read_frame(ds, 1), frames[1])


def test_writer_refusals_name_the_problem(tmp_path, rng):
    p = tmp_path / "t.nc"
    _write(p, [1], rng)
    with pytest.raises(FileExistsError, match="reopen"):
        TrajectoryWriter.create(p, _static())
    with pytest.raises(ValueError, match="n_frames = 5"):
        TrajectoryWriter.reopen(p, 5)
    st = _static()
    del st["shape_area"]
    with pytest.raises(ValueError, match="shape_area"):
        TrajectoryWriter.create(tmp_path / "u.nc", st)
    w = TrajectoryWriter.create(tmp_path / "v.nc", _static())
    f = _frame(0, 2, rng)
    f.positions = f.positions[:2]
    with pytest.raises(ValueError, match="positions"):
        w.append(f)
    f.contact_force, f.positions = None, np.zeros((N, 2))
    with pytest.raises(ValueError, match="contact_force"):
        w.append(f)
    with pytest.raises(TypeError, match="Frame"):
        w.append(dataclasses.asdict(f))
    w.close()


def test_optional_fields_can_be_left_out(tmp_path, rng):
    p = tmp_path / "t.nc"
    with TrajectoryWriter.create(p, _static(), fields=("contacts",)) as w:
        f = _frame(0, 2, rng)
        f.velocities = f.boundary = None
        w.append(f)
    with open_trajectory(p) as ds:
        assert "velocity" not in ds and "boundary" not in ds
        got = read_frame(ds, 0)
        assert got.contact_i.shape == (2,) and got.velocities is None and got.boundary is None


def test_series_round_trip_units_and_resume(tmp_path):
    p = tmp_path / "global.nc"
    units = {"stress_ratio": ("1", "sigma1 / sigma3"), "sigma3": ("Pa", "confining stress")}
    with SeriesWriter.create(p, units, config="a: 1") as w:
        for k in range(4):
            w.append({"step": 10 * k, "time": 0.1 * k, "stress_ratio": 1.0 + k})
        with pytest.raises(KeyError, match="bogus"):
            w.append({"step": 40, "bogus": 1.0})
    with open_series(p) as ds:
        assert ds.sizes["frame"] == 4
        assert ds["sigma3"].attrs["units"] == "Pa"
        assert ds["stress_ratio"].attrs["long_name"] == "sigma1 / sigma3"
        assert ds["step"].attrs["units"] == "1" and ds["time"].attrs["units"] == "s"
        assert np.all(np.isnan(ds["sigma3"].values))
        np.testing.assert_array_equal(ds["stress_ratio"].values, [1, 2, 3, 4])
        assert ds.attrs["config"] == "a: 1" and ds.attrs["dembench_version"] == dembench.__version__
    assert frames_through_step(p, 15) == 2
    with SeriesWriter.reopen(p, 2) as w:
        w.append({"step": 20, "time": 0.2, "stress_ratio": 7.0})
    with open_series(p) as ds:
        np.testing.assert_array_equal(ds["stress_ratio"].values, [1, 2, 7])
        np.testing.assert_array_equal(ds["step"].values, [0, 10, 20])


def test_standin_frames_round_trip(tmp_path, standin_frames):
    static, frames = standin_frames
    p = tmp_path / "t.nc"
    with TrajectoryWriter.create(p, static) as w:
        for f in frames:
            w.append(f)
    with open_trajectory(p) as ds:
        for k, f in enumerate(frames):
            _same_frame(read_frame(ds, k), f)
