"""The accuracy-cost study: its judgement (unit tests) and its pipeline on tiny specimens."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import accuracy_cost as ac

ROOT = Path(__file__).resolve().parents[2]


def _row(**kw):
    base = dict(wall_time=100.0, cpu_time=90.0, particle_steps=1e6, peak_stress_ratio=4.0,
                band_void_ratio=0.24, energy_balance=1e-3)
    base.update(kw)
    return base


def test_noise_floor_is_the_sample_sd_over_the_independent_specimens():
    rows = {"default": _row(peak_stress_ratio=4.0), "seed_1": _row(peak_stress_ratio=4.2),
            "seed_2": _row(peak_stress_ratio=3.9), "kn_1e3": _row(peak_stress_ratio=9.0)}
    noise = ac.noise_floor(rows)
    # sd of (4.0, 4.2, 3.9) with ddof 1: mean 4.0333, squares 0.00111+0.02778+0.01778
    assert noise["peak_stress_ratio"] == pytest.approx(math.sqrt(0.046667 / 2), rel=1e-4)
    with pytest.raises(ValueError, match="at least 3"):
        ac.noise_floor({"default": _row(), "seed_1": _row()})


def test_noise_floor_takes_the_larger_of_the_specimens_and_the_replicates_spread():
    rows = {"default": _row(peak_stress_ratio=4.0, band_void_ratio=0.24),
            "seed_1": _row(peak_stress_ratio=4.2, band_void_ratio=0.24),
            "seed_2": _row(peak_stress_ratio=3.9, band_void_ratio=0.24),
            "preset_fast": _row(peak_stress_ratio=4.0, band_void_ratio=0.20),
            "replicate_1": _row(peak_stress_ratio=4.0, band_void_ratio=0.24),
            "replicate_2": _row(peak_stress_ratio=4.0, band_void_ratio=0.28)}
    sources = ac.noise_sources(rows)
    assert sources["replicates"]["band_void_ratio"] == pytest.approx(0.04)   # sd of .20 .24 .28
    assert sources["replicates"]["peak_stress_ratio"] == 0.0
    noise = ac.noise_floor(rows)
    assert noise["band_void_ratio"] == pytest.approx(0.04)                  # the replicates'
    assert noise["peak_stress_ratio"] == pytest.approx(math.sqrt(0.046667 / 2), rel=1e-4)
    del rows["replicate_2"]                                                  # two: not counted
    assert "replicates" not in ac.noise_sources(rows)
    assert ac.noise_floor(rows)["band_void_ratio"] == 0.0


def test_judge_compares_with_the_reference_within_twice_the_noise():
    rows = {"reference": _row(peak_stress_ratio=4.00),
            "default": _row(peak_stress_ratio=4.10), "seed_1": _row(peak_stress_ratio=4.00),
            "seed_2": _row(peak_stress_ratio=3.90),                      # sd 0.1
            "fast": _row(peak_stress_ratio=4.25, energy_balance=0.05)}
    judged = ac.judge(rows)
    assert judged["missing"] is None
    v = judged["verdicts"]
    assert v["default"]["peak_stress_ratio"]["difference"] == pytest.approx(0.10)
    assert v["default"]["peak_stress_ratio"]["in_noise"]                 # 0.10 <= 0.2
    assert not v["fast"]["peak_stress_ratio"]["in_noise"]                # 0.25 > 0.2
    assert not v["fast"]["energy_balance"]["in_noise"]                   # 5 % > 1 %
    assert v["default"]["energy_balance"]["in_noise"]


def test_judge_says_what_is_missing_and_the_table_still_shows_the_values():
    rows = {"default": _row(), "kn_1e3": _row(cpu_time=30.0, peak_stress_ratio=3.1)}
    judged = ac.judge(rows)
    assert "reference" in judged["missing"] and "at least 3" in judged["missing"]
    table = ac.markdown_table(rows, judged)
    assert "Not judged yet" in table
    line = [x for x in table.splitlines() if x.startswith("| kn_1e3 ")][0]
    assert "| 3.1 |" in line and "| 3 |" in line                         # value; speed-up 90/30


def test_pareto_front_keeps_the_points_nothing_beats_in_cost_and_error():
    points = [(10.0, 0.5), (20.0, 0.2), (15.0, 0.6), (40.0, 0.2), (80.0, 0.01)]
    assert ac.pareto_front(points) == [0, 1, 4]


def _costed(cpu_time, steps, **kw):
    return _row(cpu_time=cpu_time, steps=steps, particle_steps=1500 * steps, n_particles=1500,
                predicted_time=kw.pop("predicted_time", cpu_time), eta_time=kw.pop("eta_time", cpu_time),
                inertial_number=8e-4, stiffness_over_sigma3=1e4, safety_factor=0.35,
                restitution=0.2, local_damping=0.0, final_strain=0.15, n_frames=150, **kw)


def test_preset_table_projects_the_paper_scale_run_from_the_members_own_cost(monkeypatch):
    monkeypatch.setattr(ac, "PRESETS", {"fast": "preset_fast", "paper": "default",
                                        "reference": "reference"})
    rows = {"default": _costed(1300.0, 240000), "preset_fast": _costed(325.0, 60000)}
    judged = dict(noise={}, verdicts={}, missing="the reference")
    stability = {"fast": dict(passed=8, rows=8)}
    table = ac.preset_table(rows, judged, stability)
    fast = [x for x in table.splitlines() if x.startswith("| fast ")][0].split(" | ")
    # 60000 steps to 15 % -> 96000 to 24 %; 18000 particles at 325 / (1500 * 60000) s each
    assert fast[-2] == "9.6e+04"
    assert float(fast[-1].rstrip(" |")) == pytest.approx(18000 * 96000 * 325 / 9e7 / 3600, rel=3e-3)   # 3 digits
    assert "| 4 |" in table and "8/8 rows passed" in table           # speed-up 1300 / 325
    assert "reference (not run yet)" in table
    # judged against the first reference too: one more column, its own verdict
    stiff = dict(verdicts={"preset_fast": {"steady_void_ratio": dict(difference=0.02, in_noise=False)},
                           "default": {"steady_void_ratio": dict(difference=0.0, in_noise=True)}})
    judged["verdicts"] = {"preset_fast": {"steady_void_ratio": dict(difference=0.0, in_noise=True)}}
    table = ac.preset_table(rows, judged, stability, stiff)
    assert f"all in noise vs {ac.FIRST_REFERENCE}" in table
    fast = [x for x in table.splitlines() if x.startswith("| fast ")][0].split(" | ")
    paper = [x for x in table.splitlines() if x.startswith("| paper ")][0].split(" | ")
    assert fast[9:11] == ["yes", "no"] and paper[9:11] == ["-", "yes"]


def test_cost_model_table_compares_prediction_and_eta_with_the_cpu_time():
    rows = {"default": _costed(1300.0, 240000, predicted_time=1000.0, eta_time=1100.0)}
    line = ac.cost_model_table(rows).splitlines()[-1].split(" | ")
    assert line[-2:] == ["1.30", "1.10 |"]
    # steps I safety / (strain sqrt(k_n/sigma3)) = 240000 * 8e-4 * 0.35 / (0.15 * 100)
    assert float(line[6]) == pytest.approx(240000 * 8e-4 * 0.35 / 15.0, rel=1e-3)


def test_rate_line_reads_the_old_and_the_new_log_wording():
    old = "x: frame 2 ran at 0.210 M particle-steps/s (0.209 M per CPU-second): 2 min left"
    new = "x: 9 frame(s) after the first ran at 0.250 M particle-steps/s (0.3 M per CPU-second)"
    assert ac.RATE_LINE.findall(old + "\n" + new) == ["0.209", "0.3"]


@pytest.mark.heavy
def test_quick_study_runs_judges_and_reports(tmp_path):
    """Five members on 200-pentagon specimens to 0.6 %: checks the pipeline, not the physics."""
    study = tmp_path / "study"
    proc = subprocess.run([sys.executable, str(ROOT / "experiments" / "accuracy_cost.py"), "all",
                           "--quick", "--study", str(study)], cwd=ROOT, capture_output=True,
                          text=True, timeout=1800)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    report = json.loads((study / "report.json").read_text())
    assert set(report["rows"]) == set(ac.QUICK_SETTINGS)
    assert report["missing"] is None
    rows = report["rows"]
    # the quick reference takes more steps (I / 2, safety 0.25 / 0.35): 2.8 x
    ratio = rows["reference"]["particle_steps"] / rows["default"]["particle_steps"]
    assert 2.4 < ratio < 3.2
    for name, r in rows.items():
        assert r["cpu_time"] > 0 and r["wall_time"] > 0, name
        assert np.isfinite(r["peak_stress_ratio"]) and r["peak_stress_ratio"] > 1.0, name
    # independent specimens differ, so the noise floor is not zero
    assert report["noise"]["peak_stress_ratio"] > 0
    assert report["verdicts"]["reference"]["peak_stress_ratio"]["difference"] == 0.0
    assert list(study.glob("accuracy_*.png"))
    # a second call finds every member done and runs nothing
    again = subprocess.run([sys.executable, str(ROOT / "experiments" / "accuracy_cost.py"), "run",
                            "--quick", "--study", str(study)], cwd=ROOT, capture_output=True,
                           text=True, timeout=600)
    assert again.returncode == 0 and "biaxial.py -m" not in again.stdout
    assert again.stdout.count(": done") == len(ac.QUICK_SETTINGS)


@pytest.mark.parametrize("preset", sorted(ac.PRESETS))
def test_every_preset_composes_as_the_study_member_that_measured_it(preset):
    """`+preset=<name>` runs the engine settings its study member measured."""
    from hydra import compose, initialize_config_dir

    member = ac.setting_config(ac.PRESETS[preset])
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        alone = compose("biaxial", overrides=[f"+preset={preset}"])
    for group in ("material", "loading", "specimen", "output"):
        assert alone[group] == member[group], (preset, group)


def test_the_main_jobs_defaults_are_the_fast_preset():
    """The main job runs what the study measured as `preset_fast` (docs/accuracy_cost.md)."""
    from hydra import compose, initialize_config_dir

    member = ac.setting_config(ac.PRESETS["fast"])
    from omegaconf import OmegaConf

    from dembench.presets import LOADING

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        main = compose("biaxial")
    for group in ("material", "loading", "specimen", "output"):
        ours = OmegaConf.to_container(main[group])
        if group == "loading":         # null: the rate of the presets' I at its sigma3
            assert ours["axial_strain_rate"] is None
            ours["axial_strain_rate"] = LOADING.strain_rate_at(ours["sigma3"],
                                                               ours["density_scaling"])
        assert ours == OmegaConf.to_container(member[group]), group
