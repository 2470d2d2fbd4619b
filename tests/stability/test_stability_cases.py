"""The hard cases of dembench.stability at the reduced sizes (full size: -m slow).

Every row must pass. A row that fails because of a newly found engine defect
may be listed in KNOWN with the defect, while a minimal reproducer marked
``xfail(strict=True)`` in test_stability_defects.py waits for the fix; the fix
turns the reproducer into an unexpected pass, and the entry here has to go.
D1-D6 and the limitations L1, L2 are settled (docs/stability.md, "Findings").
"""
import re

import pytest

from dembench import stability
from dembench.validation.harness import upper


KNOWN = []      # (case regex, measure regex, defect)


def known_defect(row):
    for case, measure, defect in KNOWN:
        if re.search(case, row.case) and re.search(measure, row.measure):
            return defect
    return None


def check(rows):
    assert rows
    unexpected = [r for r in rows if not r.passed and known_defect(r) is None]
    assert not unexpected, "\n".join(
        f"{r.case}: {r.measure} = {r.value:.4g} (bound {r.bound:.4g}) {r.note}"
        for r in unexpected)


HEAVY = {"stiffness_ratio"}   # ~40 s on this machine: run by CI with -m heavy


@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.heavy)
                                  if c.__name__ in HEAVY else c for c in stability.CASES],
                         ids=lambda c: c.__name__)
def test_case_quick(case):
    check(case(quick=True))


@pytest.mark.slow
@pytest.mark.parametrize("case", stability.CASES, ids=lambda c: c.__name__)
def test_case_full(case):
    check(case(quick=False))


def test_command_line_reports_and_exit_status(monkeypatch, capsys):
    def good(quick=False):
        return [upper("good case", "measure", 0.5, 1.0)]

    def bad(quick=False):
        return [upper("bad case", "measure", 2.0, 1.0, "a note")]

    monkeypatch.setattr(stability, "CASES", [good])
    assert stability.main(["--quick"]) == 0
    monkeypatch.setattr(stability, "CASES", [good, bad])
    assert stability.main(["--quick"]) == 1
    out = capsys.readouterr().out
    assert "FAILED: bad case: measure = 2" in out and "1 passed, 1 failed" in out
    assert stability.main(["--quick", "--case", "good"]) == 0


def test_non_finite_values_never_pass():
    assert not upper("c", "m", float("nan"), 1.0).passed
    assert not upper("c", "m", float("inf"), 1.0).passed


@pytest.mark.parametrize("low, high, passes", [(-0.5e-3, 0.5e-3, True),   # both inside
                                               (-2e-3, 0.5e-3, False),    # losses over-booked
                                               (-0.5e-3, 2e-3, False)])   # energy created
def test_energy_balance_row_bounds_both_signs(low, high, passes):
    from dembench.validation.observers import Monitor
    from dembench.validation.runs import balance_row

    monitor = Monitor()
    monitor.min_balance, monitor.max_balance = low * 10.0, high * 10.0     # scale 10 J
    row = balance_row("case", monitor, 10.0, 1e-3)
    assert row.passed is passes
    assert row.value == pytest.approx(max(-low, high))


@pytest.mark.heavy
def test_case_at_the_fast_end_of_the_presets():
    """The settings case at the cheapest stiffness and the longest step the study runs."""
    check(stability.at_settings(quick=True, stiffness_ratio=1e3, safety_factor=0.7))


def test_settings_command_line_runs_one_case_with_the_settings(monkeypatch):
    seen = {}

    def fake(quick=False, **settings):
        seen.update(settings, quick=quick)
        return [upper("at settings", "measure", 0.5, 1.0)]

    monkeypatch.setattr(stability, "at_settings", fake)
    assert stability.main(["--quick", "--stiffness-ratio", "3e3", "--safety-factor", "0.5",
                           "--restitution", "0.05"]) == 0
    assert seen == dict(quick=True, stiffness_ratio=3e3, safety_factor=0.5, restitution=0.05,
                        local_damping=0.0)


@pytest.mark.parametrize("argv, message", [
    (["--stiffness-ratio", "5", "--safety-factor", "0.5"], "--stiffness-ratio = 5: allowed range [10, 1e7]"),
    (["--stiffness-ratio", "1e3", "--safety-factor", "1.5"], "--safety-factor = 1.5: allowed range (0, 1]"),
    (["--stiffness-ratio", "1e3", "--safety-factor", "0.5", "--local-damping", "1"],
     "--local-damping = 1: allowed range [0, 1)"),
    (["--stiffness-ratio", "1e3"], "go together"),
])
def test_settings_command_line_names_a_bad_setting_and_its_range(argv, message, capsys):
    with pytest.raises(SystemExit):
        stability.main(argv)
    assert message in capsys.readouterr().err
