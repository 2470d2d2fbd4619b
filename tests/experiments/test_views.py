"""The experiment's views: the figures (the paper's Figs. 4-9) and the notebook on a combined dataset."""

import os
import re

import numpy as np
import pytest

from small_runs import ROOT
from synthetic_combined import DELTAS, synthetic_combined, write_synthetic_combined

from dembench.viz import experiment_figures as xf

NOTEBOOK = ROOT / "experiments" / "paper_results.ipynb"


def _is_png(path):
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _is_pdf(path):
    return path.read_bytes()[:5] == b"%PDF-"


@pytest.mark.parametrize("kind, names", [("size_effect", ("fig5_global", "fig6_band_void_ratio")),
                                         ("bedding_sweep", ("fig7_global", "fig8_band_void_ratio"))])
def test_experiment_figures_are_written_as_png_and_pdf_under_the_papers_numbers(kind, names, tmp_path):
    ds = synthetic_combined(kind, n_replicates=2, n_frames=41, incomplete=((0, 1),))
    out = xf.experiment_figures(ds, tmp_path / "figures", split_strain=0.04)
    assert [p.name for p in out["global"]] == [f"{names[0]}.png", f"{names[0]}.pdf"]
    assert [p.name for p in out["band"]] == [f"{names[1]}.png", f"{names[1]}.pdf"]
    for png, pdf in (out["global"], out["band"]):
        assert _is_png(png) and _is_pdf(pdf)
    assert out["patterns"] == []                       # no run folder at hand: said, not faked
    assert not list((tmp_path / "figures").glob("*.tmp*"))


def test_lines_draw_each_complete_replicate_and_their_mean():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    eps = np.linspace(0.0, 0.1, 5)
    y = np.arange(2 * 3 * 5, dtype=float).reshape(2, 3, 5)
    y[1, 2] = np.nan                                   # an incomplete member
    fig, ax = plt.subplots()
    xf._lines(ax, eps, y, ["C0", "C1"], ["a", "b"], scale_x=100.0, scale_y=2.0)
    lines = ax.get_lines()
    assert len(lines) == 3 + 1 + 2 + 1                 # replicates and a mean per factor value
    means = [ln for ln in lines if ln.get_label() in ("a (3)", "b (2)")]
    np.testing.assert_allclose(means[0].get_ydata(), 2.0 * y[0].mean(axis=0))
    np.testing.assert_allclose(means[1].get_ydata(), 2.0 * y[1, :2].mean(axis=0))
    np.testing.assert_allclose(means[1].get_xdata(), 100.0 * eps)
    plt.close(fig)


def test_pattern_members_are_the_papers_deltas_and_only_complete_runs():
    sweep = synthetic_combined("bedding_sweep", n_replicates=2, n_frames=41)
    assert [float(v) for v in xf.pattern_members(sweep)] == [0.0, 30.0, 60.0, 90.0]
    assert DELTAS == (0.0, 30.0, 60.0, 90.0)
    sizes = synthetic_combined("size_effect", n_replicates=2, n_frames=41, incomplete=((1, 0),))
    assert [int(v) for v in xf.pattern_members(sizes)] == [1000, 4000]
    assert [int(v) for v in xf.pattern_members(sizes, replicate=1)] == [1000, 2000, 4000]


@pytest.fixture(scope="module")
def x_run(tmp_path_factory):
    from small_runs import write_x_band_run

    return write_x_band_run(tmp_path_factory.mktemp("runs") / "x_done")


def test_patterns_figure_draws_the_last_frame_of_each_members_run_folder(x_run, tmp_path):
    ds = synthetic_combined("size_effect", n_replicates=1, n_frames=41)
    ds["run_dir"] = (("size", "replicate"), np.full((3, 1), "x_done", dtype=object))
    seen = []

    def resolve(d):
        seen.append(d)
        return x_run.parent / d

    out = xf.patterns_figure(ds, tmp_path / "fig4", run_folder=resolve)
    assert [p.suffix for p in out] == [".png", ".pdf"] and _is_png(out[0])
    assert seen == ["x_done"] * 3
    ds["run_dir"] = (("size", "replicate"), np.full((3, 1), "nowhere", dtype=object))
    assert xf.patterns_figure(ds, tmp_path / "none", run_folder=lambda d: tmp_path / d) == []


def execute_notebook(dataset, timeout=600):
    """The notebook run by nbclient on ``dataset`` (None: its default); returns its outputs' text."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(NOTEBOOK, as_version=4)
    old = os.environ.pop("DEMBENCH_COMBINED", None)
    if dataset is not None:
        os.environ["DEMBENCH_COMBINED"] = str(dataset)
    try:
        NotebookClient(nb, timeout=timeout, kernel_name="python3",
                       resources={"metadata": {"path": str(NOTEBOOK.parent)}}).execute()
    finally:
        os.environ.pop("DEMBENCH_COMBINED", None)
        if old is not None:
            os.environ["DEMBENCH_COMBINED"] = old
    text = []
    for cell in nb.cells:
        for o in cell.get("outputs", []):
            text.append(o.get("text", "") if o.output_type == "stream"
                        else o.get("data", {}).get("text/plain", ""))
    return "\n".join(text)


def test_notebook_answers_from_the_combined_dataset(tmp_path):
    import xarray as xr

    path = write_synthetic_combined(tmp_path / "combined.nc", incomplete=((1, 2),))
    text = execute_notebook(path)
    with xr.open_dataset(path) as ds:
        done = ds.where(ds["complete"]).isel(axial_strain=-1)
        e, e_s = done["void_ratio"].mean("replicate"), done["e_s"].mean("replicate")
    m = re.search(r"range across size: e ([0-9.]+), e_s ([0-9.]+)", text)
    assert m, text[-2000:]
    assert float(m.group(1)) == pytest.approx(float(e.max() - e.min()), abs=1e-4)
    assert float(m.group(2)) == pytest.approx(float(e_s.max() - e_s.min()), abs=1e-4)
    split = float(re.search(r"split at axial strain ([0-9.]+)", text).group(1))
    assert split == pytest.approx(0.04, abs=0.01)       # built into the synthetic curves
    assert "inclination (deg)" in text and "gamma_s at the end (%)" in text


def test_notebook_opens_the_kept_reduced_size_effect_by_default():
    text = execute_notebook(None)
    assert "size_effect at scale reduced: factor 'size' = [200, 400, 800], 3 replicate(s)" in text
