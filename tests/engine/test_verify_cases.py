"""The verification cases of dembench.verify, at the reduced sizes (full size: -m slow)."""
import pytest

from dembench import verify


@pytest.mark.parametrize("case", verify.CASES, ids=lambda c: c.__name__)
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
