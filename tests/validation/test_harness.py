"""The validation harness: rows pass only when finite and within bounds; tables and exit status."""
import numpy as np

from dembench.validation.harness import Comparison, information, main, upper


def test_rows_pass_only_when_finite_and_within_their_bound():
    assert Comparison("c", 1.0, 1.0, 1e-12, 1e-10).passed
    assert not Comparison("c", 1.0, 2.0, 1.0, 1e-10).passed
    for bad in (np.nan, np.inf):
        assert not Comparison("c", bad, 1.0, bad, 1e-10).passed
        assert not upper("c", "m", bad, 1.0).passed
    assert upper("c", "m", 1.0, 1.0).passed and not upper("c", "m", 1.0 + 1e-12, 1.0).passed
    row = information("c", "m (information)", 3.0)
    assert row.passed and np.isnan(row.bound) and " yes" in row.line()


def test_a_comparison_suite_prints_its_table_lists_failures_and_exits_1(tmp_path, capsys):
    def good(quick=False):
        return [Comparison("good | case", 1.0, 1.0, 0.0, 1e-10)]

    def bad(quick=False):
        return [Comparison("bad case", 1.5, 1.0, 0.5, 1e-3)]

    path = tmp_path / "table.md"
    assert main(["--quick", "--markdown", str(path)], [good, bad], Comparison, "suite") == 1
    out = capsys.readouterr().out
    assert "1 passed, 1 failed" in out and "FAILED: bad case: 1.5 against 1, error 0.5" in out
    assert "(good: " in out and "(bad: " in out
    lines = path.read_text().splitlines()
    assert lines[0].startswith("Quick run at commit ") and "2 rows, 1 failed" in lines[0]
    assert lines[2] == Comparison.MARKDOWN[0]
    assert lines[4].startswith("| good \\| case | 1 | 1 |") and lines[5].endswith("| **NO** |")
    assert main(["--case", "good"], [good, bad], Comparison, "suite") == 0
    assert "(bad: " not in capsys.readouterr().out
