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
