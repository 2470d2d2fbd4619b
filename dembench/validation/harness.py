"""The validation harness: result rows, their bounds, the printed tables and the command line.

A *case* is a function ``case(quick=False) -> list of rows``; ``quick`` selects the
reduced version the test suite runs. A suite is a list of cases and one kind of row:

* ``Comparison`` (``python -m dembench.verify``): a computed value against an
  analytic or reference one; passes when the error is finite and <= the tolerance.
* ``Bound`` (``python -m dembench.stability``): a measure against an upper bound
  (``upper``); passes when the value is finite and <= the bound. Rows made by
  ``information`` only report (no bound; they pass).

``main(argv, cases, row_type, description)`` is the command line of both: it prints
the table (one line per row, the wall time of each case), the totals and the failed
rows, optionally writes the table as markdown, and returns the exit status (1 when a
row failed).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from dataclasses import dataclass

import numba
import numpy as np


def _finite(x, fmt):
    return "" if not np.isfinite(x) else format(x, fmt)


def _md(text):
    return str(text).replace("|", "\\|")


@dataclass
class Comparison:
    """A computed value against an analytic (or reference) one."""

    case: str
    computed: float
    analytic: float
    error: float
    tolerance: float

    HEADER = f"{'case':<78} {'computed':>13} {'analytic':>13} {'error':>10} {'tol':>8} pass"
    MARKDOWN = ("| case | computed | analytic | error | tolerance | pass |", "|---|---|---|---|---|---|")
    TIMING = 78          # indent of the line with the wall time of a case

    @property
    def passed(self) -> bool:
        return bool(np.isfinite(self.error) and self.error <= self.tolerance)

    def line(self) -> str:
        return (f"{self.case:<78.78} {self.computed:>13.6g} {self.analytic:>13.6g} "
                f"{self.error:>10.3g} {self.tolerance:>8.1g} {'yes' if self.passed else 'NO'}")

    def markdown(self) -> str:
        return (f"| {_md(self.case)} | {self.computed:.6g} | {self.analytic:.6g} | "
                f"{self.error:.3g} | {self.tolerance:.1g} | {'yes' if self.passed else '**NO**'} |")

    def failure(self) -> str:
        return (f"{self.case}: {self.computed:.6g} against {self.analytic:.6g}, error "
                f"{self.error:.3g} (tolerance {self.tolerance:.1g})")


@dataclass
class Bound:
    """A measure of a case against an upper bound (``bound`` NaN: information only)."""

    case: str
    measure: str
    value: float
    bound: float
    passed: bool
    note: str = ""

    HEADER = f"{'case':<62} {'measure':<58} {'value':>10} {'bound':>9} pass"
    MARKDOWN = ("| case | measure | value | bound | pass | note |", "|---|---|---|---|---|---|")
    TIMING = 1

    def line(self) -> str:
        return (f"{self.case:<62.62} {self.measure:<58.58} {self.value:>10.3g} "
                f"{_finite(self.bound, '.3g'):>9} {'yes' if self.passed else 'NO'}"
                + (f"  [{self.note}]" if self.note else ""))

    def markdown(self) -> str:
        return (f"| {_md(self.case)} | {_md(self.measure)} | {_finite(self.value, '.3g')} | "
                f"{_finite(self.bound, '.3g')} | {'yes' if self.passed else '**NO**'} | "
                f"{_md(self.note)} |")

    def failure(self) -> str:
        return f"{self.case}: {self.measure} = {self.value:.4g} (bound {self.bound:.4g}) {self.note}"


def upper(case, measure, value, bound, note="") -> Bound:
    """A row that passes when ``value <= bound`` and ``value`` is finite."""
    value = float(value)
    return Bound(case, measure, value, float(bound),
                 bool(np.isfinite(value) and value <= bound), note)


def information(case, measure, value, note="") -> Bound:
    """A row that only reports ``value`` (its measure should say "(information)")."""
    return Bound(case, measure, float(value), np.nan, True, note)


# --------------------------------------------------------------------------- running a suite

def run_all(cases, row_type, quick=False, only=None, stream=None) -> list:
    """Run ``cases`` (those whose name contains a word of ``only``), printing the table."""
    stream = sys.stdout if stream is None else stream
    rows = []
    print(row_type.HEADER, file=stream)
    print("-" * len(row_type.HEADER), file=stream)
    t_all = time.perf_counter()
    for case in cases:
        if only and not any(o in case.__name__ for o in only):
            continue
        t0 = time.perf_counter()
        for r in case(quick=quick):
            rows.append(r)
            print(r.line(), file=stream, flush=True)
        print(f"{'':<{row_type.TIMING}} ({case.__name__}: {time.perf_counter() - t0:.1f} s)",
              file=stream, flush=True)
    print(f"wall time {time.perf_counter() - t_all:.1f} s", file=stream)
    return rows


def commit() -> str:
    """The git commit of the package's sources (``+`` when they differ from it), or 'unknown'."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, text=True,
                              capture_output=True, check=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--",
                                ".."], cwd=here, text=True, capture_output=True, check=True,
                               timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+" if dirty else "")


def write_markdown(rows, row_type, path, seconds, quick):
    """The table of ``rows`` as markdown, with the run's circumstances on its first line."""
    lines = [f"{'Quick' if quick else 'Full'} run at commit {commit()}: {len(rows)} rows, "
             f"{sum(not r.passed for r in rows)} failed, wall time {seconds:.0f} s, "
             f"numba threads {numba.config.NUMBA_NUM_THREADS}, load average "
             f"{os.getloadavg()[0]:.1f} at the end.", "", *row_type.MARKDOWN]
    lines += [r.markdown() for r in rows]
    tmp = f"{path}.tmp"
    with open(tmp, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    os.replace(tmp, path)


def main(argv, cases, row_type, description) -> int:
    """The command line of a suite; returns the exit status (1 if a row failed)."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--quick", action="store_true", help="reduced sizes, as in the test suite")
    ap.add_argument("--case", action="append", help="run only cases whose name contains this")
    ap.add_argument("--markdown", help="also write the table as markdown to this file")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = run_all(cases, row_type, quick=args.quick, only=args.case)
    if args.markdown:
        write_markdown(rows, row_type, args.markdown, time.perf_counter() - t0, args.quick)
    failed = [r for r in rows if not r.passed]
    print(f"\n{len(rows) - len(failed)} passed, {len(failed)} failed")
    for r in failed:
        print(f"FAILED: {r.failure()}")
    return 1 if failed else 0
