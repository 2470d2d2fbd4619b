import os

import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def pytest_configure(config):
    os.environ.setdefault("MPLBACKEND", "Agg")


def _fail_skipped_imports_of_dembench(report):
    """An import error in our own package is a failure, never a skip (importorskip)."""
    if report.skipped and "could not import 'dembench" in str(report.longrepr):
        report.outcome = "failed"


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    _fail_skipped_imports_of_dembench(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    _fail_skipped_imports_of_dembench(outcome.get_result())
