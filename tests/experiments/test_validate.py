"""experiments/validate.py and dembench.measure.experiment_validation on synthetic combined datasets."""

import json
import math

import numpy as np
import pytest

import validate
from dembench.measure import experiment_validation as ev
from dembench.measure import statistics as st
from synthetic_combined import synthetic_combined, write_synthetic_combined


def claim(report, start):
    found = [c for c in report["claims"] if c["claim"].startswith(start)]
    assert len(found) == 1, [c["claim"] for c in report["claims"]]
    return found[0]


@pytest.fixture(scope="module")
def size_report(tmp_path_factory):
    """validate.py on the synthetic size effect with one member unfinished."""
    out = tmp_path_factory.mktemp("size")
    path = write_synthetic_combined(out / "combined.nc", incomplete=((1, 2),))
    assert validate.main([str(path)]) == 0
    paths = validate.report_paths(path)
    return json.loads(paths["json"].read_text()), paths["markdown"].read_text(), path


def test_validate_writes_both_reports_beside_the_data(size_report):
    rep, md, path = size_report
    assert rep["members_used"] == 8 and rep["members_left_out"] == [{"factor": 2000, "replicate": 2}]
    assert rep["design"].startswith("blocks")
    assert md.startswith("# Validation of combined.nc") and "| claim | verdict | evidence |" in md
    # the run folders do not exist: the systematics are said to be missing, not invented
    assert all("error" in r["e_s_placements"] for r in rep["runs"])
    assert "Placement systematics not measured for 8 of 8 runs" in md


def test_global_ordering_and_split_are_the_built_in_ones(size_report):
    rep, _, _ = size_report
    g = rep["global"]["volumetric_strain"]
    assert g["order_ascending"] == [1000, 2000, 4000]       # smaller dilates more (more negative)
    assert [r["n"] for r in g["per_factor"]] == [3, 2, 3]
    assert rep["global"]["void_ratio"]["order_ascending"] == [4000, 2000, 1000]
    # built: extra dilation -0.012 sqrt(4000 / N) approached with a 0.02 strain scale; steady by ~20 %
    assert g["spread"] == pytest.approx(0.012 * (2 - 1), abs=0.0015)
    assert claim(rep, "Smaller specimens dilate more")["verdict"] == "holds"
    assert 0.04 <= rep["split"]["split_strain"] <= 0.05
    assert claim(rep, "The global volumetric-strain curves")["verdict"] == "holds"


def test_band_void_ratio_equivalent_and_within_the_built_value(size_report):
    rep, _, _ = size_report
    b = rep["band_void_ratio"]
    for r in b["per_factor"]:
        assert r["mean"] == pytest.approx(0.27, abs=0.004)
    assert len(b["pairs"]) == 3 and all(p["test"] == "statsmodels ttost_paired" for p in b["pairs"])
    assert b["all_equivalent"]
    assert claim(rep, "The steady band void ratio is the same")["verdict"].startswith("holds")
    assert claim(rep, "The band void ratio varies less")["verdict"] == "holds"
    for r in rep["runs"]:
        s = r["steady"]["e_s"]
        assert s["steady"] and s["g"] >= 1 and 0 < s["sem"] < 0.003


def test_angles_inclination_and_local_shear(size_report):
    rep, _, path = size_report
    ds = synthetic_combined(incomplete=((1, 2),))
    for row in rep["bands"]["per_factor"]:
        assert row["phi"] == pytest.approx(30.0, abs=1e-9)               # peak stress ratio 3
        assert row["mohr_coulomb"] == pytest.approx(60.0, abs=1e-9)
        assert row["arthur"] == pytest.approx((row["mohr_coulomb"] + row["roscoe"]) / 2, abs=1e-9)
        assert row["inclination"] == pytest.approx(56.0, abs=0.5)        # the active band only
        assert row["inclination_formed"] == pytest.approx(60.0, abs=2.0)  # one frame, sd 1 deg
        assert row["width_d"] == pytest.approx(8.0, abs=0.2)
    # psi against a naive reference: the steepest dilation of a centred 5-frame difference
    eps = ds.axial_strain.values
    for r in rep["runs"]:
        ev_ = ds.volumetric_strain.sel(size=r["factor"], replicate=r["replicate"]).values
        slope = (ev_[4:] - ev_[:-4]) / (eps[4:] - eps[:-4])
        assert r["angles"]["dilatancy_angle"] == pytest.approx(st.dilatancy_angle(slope.min()), abs=2.0)
    ls = rep["local_shear"]
    assert [r["mean"] for r in ls["per_factor"]] == pytest.approx([14 * 0.21, 10 * 0.21, 6 * 0.21], rel=0.04)
    assert ls["range"] == pytest.approx([1.26, 2.94], rel=0.04)
    assert ls["largest_at"] == 1000 and ls["anova"]["p"] < 1e-3


def test_non_equivalent_band_void_ratio_is_not_called_equivalent(tmp_path):
    ds = synthetic_combined(e_s_offsets=(0.03, 0.0, 0.0), seed=1)
    rep = ev.validate(ds)
    pairs = {(p["a"], p["b"]): p["equivalent"] for p in rep["band_void_ratio"]["pairs"]}
    assert pairs == {(1000, 2000): False, (1000, 4000): False, (2000, 4000): True}
    assert claim(rep, "The steady band void ratio is the same")["verdict"].startswith("not shown")
    assert rep["band_void_ratio"]["anova"]["p"] < 1e-3


def test_placement_family_gives_the_systematics_and_the_robustness():
    ds = synthetic_combined(seed=2, n_frames=81, replicate_sd=0.001, e_s_noise=0.002)
    offsets = [-0.006, -0.002, 0.0, 0.001, 0.004, 0.002]
    placements = {}
    for d, f, r in ((str(ds.run_dir.values[f, r]), f, r) for f in range(3) for r in range(3)):
        es = ds.e_s.values[f, r]
        placements[d] = {"placements": [
            {"options": opt, "e_s": list(es + off), "axial_strain": list(ds.axial_strain.values),
             "union_particles": 150} for opt, off in zip(ev.PLACEMENT_FAMILY, offsets)]}
    rep = ev.validate(ds, placements)
    for r in rep["runs"]:
        sys = r["e_s_placements"]
        assert sys["n"] == 6 and sys["half_range"] == pytest.approx(0.005, abs=1e-12)
        means = [p["mean"] for p in sys["placements"]]
        assert np.diff(means) == pytest.approx(np.diff(offsets), abs=1e-12)
    b = rep["band_void_ratio"]
    assert [r["sys"] for r in b["per_factor"]] == pytest.approx([0.005] * 3)
    assert len(b["by_placement"]) == 6 and b["equivalent_at_placements"] == 6
    assert "at 6 of 6 placements" in claim(rep, "The steady band void ratio is the same")["verdict"]
    # one run moved by 0.05 at one placement breaks that placement's equivalence only
    first = str(ds.run_dir.values[0, 0])
    for rr in range(3):
        placements[str(ds.run_dir.values[0, rr])]["placements"][4]["e_s"] = list(ds.e_s.values[0, rr] + 0.05)
    rep = ev.validate(ds, placements)
    assert rep["band_void_ratio"]["equivalent_at_placements"] == 5
    assert rep["runs"][0]["run_dir"] == first and rep["runs"][0]["e_s_placements"]["range"] > 0.05


def test_bedding_sweep_claims():
    rep = ev.validate(synthetic_combined("bedding_sweep", seed=3))
    assert rep["factor"] == "delta" and "split" in rep
    v = claim(rep, "The steady volumetric strain depends on delta")
    assert v["verdict"] == "holds"                       # built: delta 0 dilates most
    assert claim(rep, "The final local shear differs across delta")["verdict"] == "holds"
    assert rep["local_shear"]["largest_at"] == 0.0


def test_one_replicate_uses_the_runs_own_errors():
    ds = synthetic_combined(n_replicates=1, seed=4)
    rep = ev.validate(ds)
    assert "error" in rep["split"] and rep["split"]["split_strain"] is None     # NaN in JSON
    assert claim(rep, "The global volumetric-strain curves")["verdict"].startswith("inconclusive")
    rows = rep["global"]["volumetric_strain"]["per_factor"]
    assert all(r["se_from"].startswith("the run's") for r in rows)
    assert all(p["test"].startswith("z-TOST") for p in rep["band_void_ratio"]["pairs"])


def test_errors_name_the_problem(tmp_path):
    ds = synthetic_combined().rename({"size": "n"})
    with pytest.raises(ev.MeasureError, match="'size', 'delta'"):
        ev.validate(ds)
    with pytest.raises(ev.MeasureError, match="margin"):
        ev.validate(synthetic_combined(), margin=0)
    with pytest.raises(SystemExit):
        validate.main([str(tmp_path / "missing.nc")])


@pytest.fixture(scope="module")
def x_run(tmp_path_factory):
    """A finished synthetic run folder: an X of 7 d bands slipping to 0.3 w (3000 pentagons, 7 frames)."""
    from small_runs import write_x_band_run

    return write_x_band_run(tmp_path_factory.mktemp("runs") / "x_done")


@pytest.mark.heavy
def test_placement_family_reanalyses_the_run_folder_and_caches_it(x_run, tmp_path):
    # ~30 s CPU: three run analyses of a 3000-pentagon synthetic run
    from dembench.io import open_series, open_trajectory
    from dembench.measure.analysis import RunAnalysis

    family = [{"edge_margin": 1.5, "crossing_margin": 0.0}, {"edge_margin": 3.5, "crossing_margin": 2.0}]
    cache, logged = tmp_path / "placements.json", []
    out = ev.placement_family([x_run, tmp_path / "nowhere"], cache, family, log=logged.append)
    assert "error" in out[str(tmp_path / "nowhere")] and len(logged) == 2
    rows = out[str(x_run)]["placements"]
    assert [r["options"] for r in rows] == family
    with open_trajectory(x_run / "trajectory.nc") as traj, open_series(x_run / "global.nc") as series:
        direct = RunAnalysis(edge_margin=3.5, crossing_margin=2.0, **ev.PLACEMENT_BASE).compute(traj, series)
    assert rows[1]["e_s"] == pytest.approx(direct.e_s.values.tolist(), rel=1e-12)
    assert rows[1]["union_particles"] == direct.attrs["mask_particles_at_mask_frame"]
    # the placement is applied: further from the edge and the crossing, fewer particles
    assert rows[1]["union_particles"] < rows[0]["union_particles"]
    again = ev.placement_family([x_run], cache, family, log=logged.append)
    assert len(logged) == 2 and again[str(x_run)] == out[str(x_run)]
    # the experiment folder moved, or shipped without its runs: the cache answers by member name
    moved = tmp_path / "moved" / x_run.parent.name / x_run.name
    shipped = ev.placement_family([moved], cache, family, log=logged.append)
    assert len(logged) == 2 and shipped[str(moved)] == out[str(x_run)]
    assert "error" in ev.placement_family([moved], cache, family + [{"edge_margin": 9.0}],
                                          log=logged.append)[str(moved)]


def test_validate_runs_as_a_command_from_another_folder(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    data = write_synthetic_combined(tmp_path / "combined.nc", n_frames=61, seed=5)
    script = Path(validate.__file__).resolve()
    proc = subprocess.run([sys.executable, str(script), "combined.nc", "--no-placements"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "wrote combined_validation.md" in proc.stdout
    rep = json.loads((tmp_path / "combined_validation.json").read_text())
    assert rep["dataset"] == "combined.nc" and all("error" in r["e_s_placements"] for r in rep["runs"])
    assert data.exists() and not (tmp_path / "combined_placements.json").exists()


def test_replicates_needed_and_smallest_margin():
    d = 0.005
    v = np.array([[0.27, 0.28], [0.29, 0.30]]) + np.array([[d, -d], [-d, d]])    # two-way residuals +-d
    need = ev._replicates_needed(v, 0.01, 0.05, blocked=True)
    assert need["replicate_sd"] == pytest.approx(2 * d)
    z = 1.6448536269514722 + 1.2815515655446004
    assert need["replicates_needed"] == math.ceil(2 * z ** 2)               # sd equal to the margin
    one = ev._replicates_needed(np.array([[0.0, 0.02], [0.01, 0.03]]), 0.01, 0.05, blocked=False)
    assert one["replicate_sd"] == pytest.approx(math.sqrt(2e-4))
    rep = ev.validate(synthetic_combined(e_s_offsets=(0.008, 0.0, 0.0), seed=6))
    for p in rep["band_void_ratio"]["pairs"]:
        assert p["equivalent"] == (p["margin_needed"] < 0.01)
        assert p["margin_needed"] >= abs(p["difference"])


def test_a_run_that_only_contracts_has_no_dilatancy_angle_and_does_not_stop_the_report():
    # a smoke-sized run: the membrane still compacts the specimen, d eps_v / d eps_a > 1 throughout
    ds = synthetic_combined(n_replicates=2, n_frames=41, seed=3)
    eps = ds["axial_strain"].values
    ds["volumetric_strain"].loc[dict(size=1000, replicate=0)] = 1.5 * eps
    rep = ev.validate(ds)
    run = next(r for r in rep["runs"] if r["factor"] == 1000 and r["replicate"] == 0)
    assert run["angles"]["max_dilation_rate"] == pytest.approx(1.5, abs=1e-9)
    assert run["angles"]["dilatancy_angle"] is None and run["angles"]["roscoe"] is None   # NaN as null
    other = next(r for r in rep["runs"] if r["factor"] == 2000 and r["replicate"] == 0)
    assert math.isfinite(other["angles"]["dilatancy_angle"]) and other["angles"]["dilatancy_angle"] > 0


def test_specimen_fitness_against_the_issues_criteria():
    ds = synthetic_combined("bedding_sweep", n_replicates=2, n_frames=41, seed=4)
    nominal = ds["delta"].values[:, None]                          # 0, 30, 60, 90
    dev = np.array([[1.0, -1.0], [0.5, 2.5], [-0.2, 0.0], [1.9, -1.5]])
    measured = nominal + dev
    measured[0, 0] = 181.0                                         # a direction: 1 deg from 0
    aniso = np.full((4, 2), 0.30)
    aniso[2, 1] = 0.345                                            # +15 % of the median 0.30
    e0 = np.full((4, 2), 0.173)
    e0[3, 0] = 0.179
    ds["delta_measured"] = (("delta", "replicate"), measured)
    ds["anisotropy"] = (("delta", "replicate"), aniso)
    ds["initial_void_ratio"] = (("delta", "replicate"), e0)
    ds["delta_trimmed"] = (("delta", "replicate"), nominal + 0.1 * dev)
    ds["bedding_correction"] = (("delta", "replicate"), np.full((4, 2), -3.25))
    cut = np.full((4, 2), 0.30)
    cut[1, 0] = 0.36                                               # lost 1/6 in consolidation
    cut[2, 1] = 0.33                                               # gained 4.5 %
    ds["anisotropy_trimmed"] = (("delta", "replicate"), cut)
    cuts = np.ones((4, 2), dtype=np.int64)
    cuts[1, 1] = 3
    ds["bedding_cuts"] = (("delta", "replicate"), cuts)
    sp = ev.specimen_fitness(ds)
    rows = {(r["factor"], r["replicate"]): r for r in sp["rows"]}
    assert rows[(0.0, 0)]["delta_deviation"] == pytest.approx(1.0)
    assert rows[(30.0, 1)]["trimmed_deviation"] == pytest.approx(0.25)
    assert rows[(30.0, 1)]["bedding_correction"] == -3.25
    assert rows[(30.0, 1)]["delta_deviation"] == pytest.approx(2.5) and not rows[(30.0, 1)]["delta_ok"]
    assert rows[(60.0, 1)]["anisotropy_relative"] == pytest.approx(0.15) and not rows[(60.0, 1)]["anisotropy_ok"]
    assert not rows[(90.0, 0)]["void_ratio_ok"] and rows[(90.0, 1)]["void_ratio_ok"]
    assert rows[(30.0, 0)]["anisotropy_kept"] == pytest.approx(-1 / 6)
    assert not rows[(30.0, 0)]["anisotropy_kept_ok"] and rows[(60.0, 1)]["anisotropy_kept_ok"]
    assert rows[(30.0, 1)]["bedding_cuts"] == 3
    assert sp["summary"] == {"delta_ok": {"n": 8, "met": 7}, "anisotropy_ok": {"n": 8, "met": 7},
                             "anisotropy_kept_ok": {"n": 8, "met": 7},
                             "void_ratio_ok": {"n": 8, "met": 7}}
    # sampling: sqrt((1/2 - a^2) / N) / a at the median a = 0.30 and the members' N
    n = ds["n_particles"].values
    assert sp["anisotropy_sampling_sd"] == pytest.approx(np.sqrt((0.5 - 0.09) * np.mean(1.0 / n)) / 0.30)
    assert sp["anisotropy_relative_sd"] == pytest.approx(np.std(aniso / 0.30 - 1.0, ddof=1))
    assert sp["largest_delta_deviation"] == pytest.approx(2.5)
    rep = ev.validate(ds)
    assert claim(rep, "Every specimen carries its bedding")["verdict"] == "does not hold (1 of 8 outside)"
    assert claim(rep, "Every specimen starts at")["verdict"] == "does not hold (1 of 8 outside)"
    assert claim(rep, "Consolidation keeps")["verdict"] == "does not hold (1 of 8 outside)"
    md = ev.markdown_report(rep)
    assert "## Specimens after consolidation" in md and \
        "| 30.0 | 1 | 30.0 | 32.50 | +2.50 | +0.25 | -3.25 | 3 | 0.300 |" in md
    assert "| 0.1790 | n/a |" in md and "e0 is judged on the outline definition." in md
    # judged on the definition the experiment consolidated to (the dataset says which)
    interior = np.full((4, 2), 0.150)
    interior[1, 1] = 0.173
    ds["initial_void_ratio_interior"] = (("delta", "replicate"), interior)
    ds.attrs["void_ratio_definition"] = "interior"
    sp = ev.specimen_fitness(ds)
    assert sp["summary"]["void_ratio_ok"] == {"n": 8, "met": 1}
    assert sp["initial_void_ratio_range"] == [0.15, 0.173] == sp["initial_void_ratio_interior_range"]
    assert sp["initial_void_ratio_outline_range"] == [0.173, 0.179]
    assert [r["initial_void_ratio"] for r in sp["rows"]][:4] == [0.15, 0.15, 0.15, 0.173]
    assert "on the interior definition (global.nc, first frame) 0.1500-0.1730; outline " \
        "0.1730-0.1790" in claim(ev.validate(ds), "Every specimen starts at")["evidence"]
    ds.attrs["void_ratio_definition"] = "box"
    with pytest.raises(ev.MeasureError, match=r"void_ratio_definition = 'box': allowed values"):
        ev.specimen_fitness(ds)
    del ds.attrs["void_ratio_definition"]
    # the size effect's nominal delta is 0 (no attribute); unrecorded fabric is not judged
    sizes = synthetic_combined(n_replicates=2, n_frames=41)
    sp = ev.specimen_fitness(sizes)
    assert sp["summary"]["delta_ok"] == {"n": 0, "met": 0}
    assert claim(ev.validate(sizes), "Every specimen carries")["verdict"] == "inconclusive (not recorded)"


def test_boundary_fitness_against_the_issues_criteria():
    ds = synthetic_combined("bedding_sweep", n_replicates=2, n_frames=41, seed=4)
    shape = (ds.sizes["delta"], ds.sizes["replicate"], ds.sizes["axial_strain"])
    eps = ds["axial_strain"].values
    applied = np.full(shape, 1e5)
    k = np.arange(shape[2])
    wave = np.where(k % 2 == 0, 1.0, -1.0)                          # +-a around the pressure: RMS a
    amp = np.full(shape[:2], 0.01)
    amp[1, 0] = 0.03
    lw = applied * (1.0 + amp[:, :, None] * wave)
    lw[:, :, 0] = 0.5e5                                             # the first frame is not the test
    a1 = np.full(shape, 0.01)
    a1[2, 1, eps >= 0.5 * eps.max()] = -0.04                        # outside only in the steady half
    a1[3, 0, eps < 0.5 * eps.max()] = 0.2                           # outside only before it
    vars3 = (("delta", "replicate", "axial_strain"))
    ds["sigma3_boundary"] = (vars3, applied)
    ds["sigma3_love_weber"] = (vars3, lw)
    ds["sigma1_agreement"] = (vars3, a1)
    ds["sigma3_agreement"] = (vars3, lw / applied - 1.0)
    platen = np.full(shape, 2.5e5)
    virial = platen * 1.05                                          # the membrane carries 5 %
    lw_all = virial * (1.0 + 0.002 * wave)
    lw_all[0, 1, eps >= 0.5 * eps.max()] = virial[0, 1, 0] * 1.04    # one run's numerics off by 4 %
    ds["sigma1_boundary"] = (vars3, platen)
    ds["sigma1_boundary_virial"] = (vars3, virial)
    ds["sigma1_love_weber_all"] = (vars3, lw_all)
    ds["sigma3_membrane"] = (vars3, lw)                             # what the membrane holds
    ds["sigma3_boundary_virial"] = (vars3, lw + 0.05 * applied)     # the platens add 5 %
    ds["sigma3_love_weber_all"] = (vars3, 1.06 * applied)
    ds["void_ratio_interior"] = ds["void_ratio"] - 0.01
    bd = ev.boundary_fitness(ds)
    rows = {(r["factor"], r["replicate"]): r for r in bd["rows"]}
    assert all(r["platen_share"] == pytest.approx(0.05) and r["sigma3_average_rms"] == pytest.approx(0.06)
               and r["surface_voids"] == pytest.approx(0.01) for r in bd["rows"])
    assert rows[(0.0, 0)]["sigma3_rms"] == pytest.approx(0.01, rel=1e-9) and rows[(0.0, 0)]["sigma3_ok"]
    assert rows[(30.0, 0)]["sigma3_rms"] == pytest.approx(0.03, rel=1e-9) and not rows[(30.0, 0)]["sigma3_ok"]
    assert rows[(60.0, 1)]["sigma1_agreement"] == pytest.approx(-0.04) and not rows[(60.0, 1)]["sigma1_ok"]
    assert rows[(90.0, 0)]["sigma1_agreement"] == pytest.approx(0.01) and rows[(90.0, 0)]["sigma1_ok"]
    assert bd["summary"] == {"sigma3_ok": {"n": 8, "met": 7}, "sigma1_ok": {"n": 8, "met": 7},
                             "virial_ok": {"n": 8, "met": 7}}
    assert not rows[(0.0, 1)]["virial_ok"] and rows[(30.0, 1)]["virial_ok"]
    assert all(r["membrane_share"] == pytest.approx(0.05) for r in bd["rows"])
    assert rows[(0.0, 1)]["virial_agreement"] == pytest.approx(0.04)
    assert abs(rows[(30.0, 1)]["virial_agreement"]) < 0.002
    assert bd["virial_agreement_range"][1] == pytest.approx(0.04)
    rep = ev.validate(ds)
    assert claim(rep, "The membrane holds sigma3")["verdict"] == "does not hold (1 of 8 outside)"
    assert claim(rep, "Platen and Love-Weber sigma1")["verdict"] == "does not hold (1 of 8 outside)"
    assert claim(rep, "The boundary's load")["verdict"] == "does not hold (1 of 8 outside)"
    md = ev.markdown_report(rep)
    assert "## The membrane and the platens" in md and "| 30.0 | 0 | 3.00% |" in md
    # without the stress series nothing is judged
    bare = synthetic_combined(n_replicates=2, n_frames=41)
    bare = bare.drop_vars([v for v in ("sigma3_love_weber", "sigma1_agreement") if v in bare])
    assert ev.boundary_fitness(bare)["summary"]["sigma3_ok"] == {"n": 0, "met": 0}
    assert claim(ev.validate(bare), "The membrane holds")["verdict"] == "inconclusive (not recorded)"
