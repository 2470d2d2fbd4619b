"""The verification cases of dembench.verify, at the reduced sizes (full size: -m slow)."""
import pytest

from dembench import verify


HEAVY = {"energy_drift"}      # ~40 s on this machine: run by CI with -m heavy


@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.heavy)
                                  if c.__name__ in HEAVY else c for c in verify.CASES],
                         ids=lambda c: c.__name__)
def test_case_quick(case):
    rows = case(quick=True)
    assert rows
    failed = [r for r in rows if not r.passed]
    assert not failed, failed


@pytest.mark.slow
@pytest.mark.parametrize("case", verify.CASES, ids=lambda c: c.__name__)
def test_case_full(case):
    failed = [r for r in case(quick=False) if not r.passed]
    assert not failed, failed
