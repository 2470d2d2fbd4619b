"""The measurement-side sweep of the accuracy study (experiments/accuracy_measurement.py)."""

import json

import numpy as np
import pytest

import accuracy_measurement as am
from small_runs import X_BAND_STRAINS, write_x_band_run
from dembench.io import open_series, open_trajectory
from dembench.measure.analysis import RunAnalysis

EPS = X_BAND_STRAINS


@pytest.fixture(scope="module")
def x_runs(tmp_path_factory):
    """A finished synthetic run (an X of 7 d bands slipping to 0.3 w, 3000 pentagons) and an unfinished one."""
    root = tmp_path_factory.mktemp("study")
    write_x_band_run(root / "x_done", EPS)
    (root / "x_done" / "status.json").write_text(json.dumps({"done": True}))
    (root / "x_running").mkdir()
    (root / "x_running" / "trajectory.nc").touch()
    (root / "x_running" / "status.json").write_text(json.dumps({"done": False}))
    return root


def test_knob_options():
    assert am.knob_options("triangles", "sized:2") == {"triangles": "sized", "triangle_size": 2.0}
    assert am.knob_options("triangles", "delaunay") == {"triangles": "delaunay"}
    assert am.knob_options("width_fraction_fixed", 0.45) == {"width_fraction": 0.45, "min_particles": 0}
    assert am.knob_options("mask_frame", "strain:0.10", EPS) == {"mask_frame": 5}
    assert am.knob_options("mask_frame", -1, EPS) == {"mask_frame": -1}
    with pytest.raises(ValueError, match="never reaches axial strain 0.2"):
        am.knob_options("mask_frame", "strain:0.2", EPS)
    for knob, values in am.KNOBS.items():          # every listed value is a valid analysis
        for v in values:
            RunAnalysis(**am.BASE, **am.knob_options(knob, v, np.linspace(0.0, 0.15, 151)))


def test_noise_floor_and_spreads():
    rows = [dict(run=r, knob=k, value=v, e_s=e, default=dflt) for r, k, v, e, dflt in (
        ("default", "edge_margin", 1.5, 0.24, True), ("default", "edge_margin", 2.5, 0.25, False),
        ("default", "edge_margin", 3.5, 0.21, False), ("seed_1", "edge_margin", 1.5, 0.27, True),
        ("seed_2", "edge_margin", 1.5, 0.25, True), ("seed_1", "edge_margin", 3.5, 0.30, False),
        ("default", "pixels_per_diameter", 32.0, 0.24, True))]
    # sd of (0.24, 0.27, 0.25) with ddof 1: mean 0.2533, squared deviations 1.78e-4, 2.78e-4, 1.1e-5
    assert am.noise_floor(rows) == pytest.approx(np.sqrt(4.667e-4 / 2), rel=1e-3)
    assert np.isnan(am.noise_floor(rows[:4]))
    sp = am.spreads(rows)
    assert sp["edge_margin"] == pytest.approx({"default": 0.04, "seed_1": 0.03, "seed_2": 0.0})
    assert sp["pixels_per_diameter"] == {"default": 0.0}


def test_finished_runs_are_those_marked_done(x_runs):
    assert [p.name for p in am.finished_runs(x_runs)] == ["x_done"]


def test_sweep_gives_the_plateau_of_the_analysis_and_caches_it(x_runs, tmp_path):
    run, cache = x_runs / "x_done", tmp_path / "cache.json"
    cases = [("edge_margin", 1.5, None), ("grid", "e3.5/c2", {"edge_margin": 3.5, "crossing_margin": 2.0})]
    logged = []
    rows = am.sweep([run], cases, cache, steady_from=0.10, log=logged.append)
    assert len(logged) == 2 and [r["knob"] for r in rows] == ["edge_margin", "grid"]
    assert [r["default"] for r in rows] == [True, False]
    with open_trajectory(run / "trajectory.nc") as traj, open_series(run / "global.nc") as series:
        direct = RunAnalysis(edge_margin=3.5, crossing_margin=2.0, **am.BASE).compute(traj, series)
    e_s = direct.e_s.values
    # the plateau is the frames at axial strain >= 0.10 only (the last two), and it differs from all frames
    assert rows[1]["e_s"] == pytest.approx(e_s[5:].mean(), rel=1e-12)
    assert rows[1]["e_s_sd"] == pytest.approx(np.std(e_s[5:], ddof=1), rel=1e-12)
    assert abs(e_s[5:].mean() - e_s.mean()) > 1e-4
    assert rows[1]["gamma_s"] == pytest.approx(float(direct.gamma_s.values[-1]), rel=1e-12)
    assert rows[1]["union_particles"] == direct.attrs["mask_particles_at_mask_frame"]
    assert rows[1]["masks"] == [str(m) for m in direct.mask.values]
    # the placement knob is applied: masks further from the edge and the crossing hold fewer particles
    assert rows[1]["union_particles"] < rows[0]["union_particles"]
    assert 50 < rows[1]["inclination"] < 60 and rows[1]["cpu_s"] > 0
    # a second sweep repeats no analysis
    again = am.sweep([run], cases, cache, steady_from=0.10, log=logged.append)
    assert len(logged) == 2 and json.dumps(again, sort_keys=True) == json.dumps(rows, sort_keys=True)
    table = am.markdown_table(rows).splitlines()
    assert len(table) == 2 + len(rows) and f"| {rows[1]['e_s']:.4f} |" in table[3]
    pivot = am.markdown_pivot(rows)
    assert "| grid | **spread** | 0.000 |" in pivot
    assert f"| grid | e3.5/c2 | {rows[1]['e_s']:.3f} ({rows[1]['union_particles']}) |" in pivot


def test_command_line_refuses_unknown_knobs_and_bad_options(x_runs, capsys):
    run = str(x_runs / "x_done")
    with pytest.raises(SystemExit):
        am.main(["--runs", run, "--knobs", "edge_margin,bogus"])
    assert "unknown ['bogus']" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        am.main(["--runs", run, "--set", "active_fraction=half"])
    assert "--set: expected OPTION=VALUE" in capsys.readouterr().err
