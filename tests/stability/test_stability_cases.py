"""The hard cases of dembench.stability at the reduced sizes (full size: -m slow).

Rows that fail because of a known engine defect (D...) are listed in KNOWN with
the defect they show; each defect has a minimal reproducer marked
``xfail(strict=True)`` in test_stability_defects.py, so that fixing it turns the
reproducer into an unexpected pass and the entry here has to go. Two limitations
(L...) that are not bugs, only failures to meet a stated tolerance, are listed
too (docs/stability.md, "Findings"). Any other failing row fails the test.
"""
import re

import pytest

from dembench import stability

COARSE_IMPACT = ("L1: an impact resolved at 20 % overlap per step (guard raised to 0.9) "
                 "does not conserve energy; the default guard stops it")
RANDOM_WALK = ("L2: undamped energy random-walks through non-smooth contact events: "
               "~0.3 % in 1e6 default steps, ~8 x less at half the step")

KNOWN = [
    (r"high-speed impact .*guard 0\.9", r"energy gained|energy balance|outcome: resolved",
     COARSE_IMPACT),
    (r"undamped packing of 64, 1e\+06 steps", r"energy gained|energy balance|E - E0|drift",
     RANDOM_WALK),
]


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


@pytest.mark.parametrize("case", stability.CASES, ids=lambda c: c.__name__)
def test_case_quick(case):
    check(case(quick=True))


@pytest.mark.slow
@pytest.mark.parametrize("case", stability.CASES, ids=lambda c: c.__name__)
def test_case_full(case):
    check(case(quick=False))


def test_command_line_reports_and_exit_status(monkeypatch, capsys):
    def good(quick=False):
        return [stability.upper("good case", "measure", 0.5, 1.0)]

    def bad(quick=False):
        return [stability.upper("bad case", "measure", 2.0, 1.0, "a note")]

    monkeypatch.setattr(stability, "CASES", [good])
    assert stability.main(["--quick"]) == 0
    monkeypatch.setattr(stability, "CASES", [good, bad])
    assert stability.main(["--quick"]) == 1
    out = capsys.readouterr().out
    assert "FAILED: bad case: measure = 2" in out and "1 passed, 1 failed" in out
    assert stability.main(["--quick", "--case", "good"]) == 0


def test_non_finite_values_never_pass():
    assert not stability.upper("c", "m", float("nan"), 1.0).passed
    assert not stability.upper("c", "m", float("inf"), 1.0).passed
