"""Figures of a combined experiment: the counterparts of the paper's Figs. 4-9.

Each function takes the combined dataset (``dembench.open_experiment``,
docs/experiments.md) and writes one figure as PNG and PDF (through temporary
names). Replicates are thin lines, the mean over a factor value's complete
replicates a thick one; the colour is the factor value (size or delta).

=========================  ====================  ======================
figure                     size effect           bedding sweep
=========================  ====================  ======================
the deformed specimens     Fig. 4                Fig. 9
global responses           Fig. 5                Fig. 7
band void ratio            Fig. 6                Fig. 8
=========================  ====================  ======================

The band figure adds two panels the paper discusses in its text: the void ratios
of the specimen and of the band against axial strain (which of the two converges
across the factor), and the band's accumulated shear strain against axial strain
(the relation of Fig. 9 and the paper's 120 % - 370 % range at 24 %).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..measure.experiment_validation import _complete, _grid, factor_name

PAPER_NUMBERS = {"size": {"patterns": 4, "global": 5, "band": 6},
                 "delta": {"patterns": 9, "global": 7, "band": 8}}
"""The paper's figure number of each view, per factor."""

PATTERN_DELTAS = (0.0, 30.0, 60.0, 90.0)
"""The bedding angles the paper's Fig. 9 shows (others are used when these are missing)."""


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, stem: Path, dpi: int = 130) -> list[Path]:
    plt = _pyplot()
    out = []
    for suffix in (".png", ".pdf"):
        path = stem.with_suffix(suffix)
        tmp = path.with_name(path.stem + ".tmp" + suffix)
        fig.savefig(tmp, dpi=dpi)
        tmp.replace(path)
        out.append(path)
    plt.close(fig)
    return out


def _label(factor: str, value) -> str:
    return f"N = {int(value)}" if factor == "size" else f"delta = {float(value):g} deg"


def _colours(n: int):
    plt = _pyplot()
    cmap = plt.get_cmap("viridis")
    return [cmap(x) for x in np.linspace(0.0, 0.85, max(n, 1))]


def _factor_lines(ds):
    """The factor's name, the axial strain (frames,), and a colour and a label per factor value."""
    factor = factor_name(ds)
    values = ds[factor].values
    return (factor, np.asarray(ds["axial_strain"].values, dtype=np.float64), _colours(values.size),
            [_label(factor, v) for v in values])


def _curves(ds, var, factor) -> np.ndarray:
    """(F, R, frames) values of a per-frame variable; NaN for incomplete members, and
    everywhere when no member has it (e.g. ``e_s`` when no run found a band)."""
    if var not in ds:
        return np.full((ds.sizes[factor], ds.sizes["replicate"], ds.sizes["axial_strain"]), np.nan)
    y = _grid(ds, var, factor).copy()
    y[~_complete(ds, factor)] = np.nan
    return y


def _lines(ax, x, y, colours, labels, scale_x=1.0, scale_y=1.0, ls="-", mean_only=False):
    """Thin replicate lines and the thick mean, one colour per factor value.

    x : (frames,) or (F, R, frames); y : (F, R, frames)
    """
    for f in range(y.shape[0]):
        xf = np.broadcast_to(x, y.shape)[f]
        if not mean_only:
            for r in range(y.shape[1]):
                if np.isfinite(y[f, r]).any():
                    ax.plot(scale_x * xf[r], scale_y * y[f, r], color=colours[f], lw=0.6,
                            alpha=0.45, ls=ls)
        have = np.isfinite(y[f]).any(axis=1)
        if have.any():
            with np.errstate(invalid="ignore"):
                xm = np.nanmean(xf[have], axis=0) if np.ndim(x) == 3 else xf[0]
                ym = np.nanmean(y[f][have], axis=0)
            ax.plot(scale_x * xm, scale_y * ym, color=colours[f], lw=1.8, ls=ls,
                    label=f"{labels[f]} ({int(have.sum())})" if labels else None)


def global_figure(ds, stem, split_strain: float | None = None, title: str | None = None) -> list[Path]:
    """Fig. 5 / Fig. 7: stress ratio and volumetric strain against axial strain.

    Parameters
    ----------
    ds : the combined dataset
    stem : path without suffix; ``.png`` and ``.pdf`` are written
    split_strain : axial strain (1) from which the curves differ (the validation's
        split test), drawn as a vertical line when given and finite

    Returns
    -------
    list of Path
        The PNG and the PDF.
    """
    plt = _pyplot()
    factor, eps, colours, labels = _factor_lines(ds)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.5, 7.5), sharex=True)
    _lines(a1, eps, _curves(ds, "stress_ratio", factor), colours, labels, scale_x=100.0)
    # compression positive as in the paper: dilation plots below zero
    _lines(a2, eps, _curves(ds, "volumetric_strain", factor), colours, None, scale_x=100.0,
           scale_y=100.0)
    a1.set_ylabel(r"stress ratio $\sigma_1/\sigma_3$")
    a2.set_ylabel("volumetric strain (%)\n(compression +, dilation -)")
    a2.set_xlabel("axial strain (%)")
    a2.axhline(0.0, color="0.5", lw=0.6)
    if split_strain is not None and np.isfinite(split_strain):
        for a in (a1, a2):
            a.axvline(100.0 * split_strain, color="C3", lw=0.8, ls=":")
        a2.text(100.0 * split_strain, a2.get_ylim()[1], f" split at {100 * split_strain:.1f} %",
                color="C3", va="top", fontsize=8)
    for a in (a1, a2):
        a.grid(alpha=0.3)
    a1.legend(frameon=False, fontsize=8, title="(complete replicates)", title_fontsize=7)
    fig.suptitle(title or f"Fig. {PAPER_NUMBERS[factor]['global']}: global responses")
    fig.tight_layout()
    return _save(fig, Path(stem))


def band_figure(ds, stem, title: str | None = None) -> list[Path]:
    """Fig. 6 / Fig. 8: the band void ratio against the band's accumulated shear strain.

    Three panels: (a) e_s against gamma_s (the paper's figure); (b) the specimen's
    void ratio (dashed) and the band's (solid) against axial strain; (c) gamma_s
    against axial strain. The band is the union of the masks (``e_s``, ``gamma_s``).

    Returns
    -------
    list of Path
        The PNG and the PDF.
    """
    plt = _pyplot()
    factor, eps, colours, labels = _factor_lines(ds)
    e_s = _curves(ds, "e_s", factor)
    gamma = _curves(ds, "gamma_s", factor)
    e = _curves(ds, "void_ratio", factor)
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(15, 4.8))
    for f in range(e_s.shape[0]):
        for r in range(e_s.shape[1]):
            if np.isfinite(e_s[f, r]).any():
                a1.plot(100.0 * gamma[f, r], e_s[f, r], color=colours[f], lw=0.8, alpha=0.8,
                        label=labels[f] if r == 0 or not np.isfinite(e_s[f, :r]).any() else None)
    a1.set_xlabel("accumulated local shear strain of the band (%)")
    a1.set_ylabel("void ratio in the band, e_s")
    _lines(a2, eps, e_s, colours, labels, scale_x=100.0)
    _lines(a2, eps, e, colours, None, scale_x=100.0, ls="--", mean_only=True)
    a2.set_xlabel("axial strain (%)")
    a2.set_ylabel("void ratio: band e_s (solid), specimen e (dashed)")
    _lines(a3, eps, gamma, colours, labels, scale_x=100.0, scale_y=100.0)
    a3.set_xlabel("axial strain (%)")
    a3.set_ylabel("accumulated local shear strain of the band (%)")
    for a in (a1, a2, a3):
        a.grid(alpha=0.3)
    if np.isfinite(e_s).any():
        a1.legend(frameon=False, fontsize=8)
    else:
        a1.text(0.5, 0.5, "no member has local measures", transform=a1.transAxes, ha="center")
    fig.suptitle(title or f"Fig. {PAPER_NUMBERS[factor]['band']}: void ratio inside the shear bands")
    fig.tight_layout()
    return _save(fig, Path(stem))


def pattern_members(ds, replicate: int = 0) -> list:
    """The factor values the deformed-specimen figure shows (all sizes; the paper's deltas)."""
    factor = factor_name(ds)
    values = [v for v in ds[factor].values]
    if factor == "delta":
        chosen = [v for v in values if float(v) in PATTERN_DELTAS]
        values = chosen if len(chosen) >= 2 else values
    done = _complete(ds, factor)
    r = list(ds["replicate"].values).index(replicate)
    index = {v: k for k, v in enumerate(ds[factor].values)}
    return [v for v in values if done[index[v], r]]


def patterns_figure(ds, stem, run_folder=None, replicate: int = 0,
                    title: str | None = None) -> list[Path]:
    """Fig. 4 / Fig. 9: the last frame of one replicate per factor value, with its masks.

    Panels share one length scale (so that the sizes compare as in Fig. 4);
    particles are coloured by their rotation since the start of shearing, the masks
    of the run analysis are gold and the detected band lines green.

    Parameters
    ----------
    ds : the combined dataset; its ``run_dir`` names each member's run folder
    run_folder : callable(str) -> Path, optional
        Turns a ``run_dir`` entry into the folder (e.g. relative to the dataset);
        default: the entry as it is.
    replicate : which replicate to draw

    Returns
    -------
    list of Path
        The PNG and the PDF; empty when no member's run folder holds a trajectory.
    """
    import xarray as xr

    from ..io import open_trajectory, read_frame, read_static
    from .biaxial_figure import draw_specimen, rotation_scale

    plt = _pyplot()
    factor = factor_name(ds)
    if "run_dir" not in ds:
        return []
    resolve = run_folder or Path
    panels = []
    for v in pattern_members(ds, replicate):
        folder = resolve(str(ds["run_dir"].sel({factor: v, "replicate": replicate}).item()))
        if (Path(folder) / "trajectory.nc").exists():
            panels.append((v, Path(folder)))
    if not panels:
        return []
    loaded, turns = [], []
    for v, folder in panels:
        with open_trajectory(folder / "trajectory.nc") as traj:
            frame, static = read_frame(traj, -1), read_static(traj)
        local = None
        if (folder / "local.nc").exists():
            with xr.open_dataset(folder / "local.nc") as f:
                local = f.load()
        p = frame.positions
        loaded.append((v, frame, static, local, p.min(axis=0), p.max(axis=0)))
        ref = static.get("initial_angle", frame.angles)
        turns.append(np.degrees(frame.angles - np.asarray(ref)))
    widths = [hi[0] - lo[0] for *_, lo, hi in loaded]
    height = max(hi[1] - lo[1] for *_, lo, hi in loaded)
    pad = 0.03 * height
    fig = plt.figure(figsize=(min(18.0, 3.0 + 8.0 * sum(widths) / height), 8.0))
    lim = rotation_scale(np.concatenate(turns))          # one colour scale for every panel
    # the colour bar in a column of its own, so that every panel keeps the one length scale
    gs = fig.add_gridspec(1, len(loaded) + 1, width_ratios=widths + [0.05 * max(widths)])
    for k, (v, frame, static, local, lo, hi) in enumerate(loaded):
        ax = fig.add_subplot(gs[0, k])
        n = draw_specimen(ax, frame, static, local=local, colorbar=False, rotation_limit=lim)
        mid = 0.5 * (lo + hi)
        ax.set_xlim(mid[0] - 0.5 * widths[k] - pad, mid[0] + 0.5 * widths[k] + pad)
        ax.set_ylim(mid[1] - 0.5 * height - pad, mid[1] + 0.5 * height + pad)
        ax.set_title(f"{_label(factor, v)}\n{n} particles", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(ax.collections[0], cax=fig.add_subplot(gs[0, -1]),
                 label="rotation since the start of shearing (deg)")
    eps = 100.0 * float(np.nanmax(ds["axial_strain"].values))
    fig.suptitle(title or f"Fig. {PAPER_NUMBERS[factor]['patterns']}: the specimens at axial "
                 f"strain {eps:.1f} % (replicate {replicate}; masks gold, band lines green)")
    return _save(fig, Path(stem))


def experiment_figures(ds, folder, run_folder=None, split_strain: float | None = None) -> dict:
    """All three figures of an experiment into ``folder`` (created if needed).

    Returns
    -------
    dict
        ``{"global": [png, pdf], "band": [...], "patterns": [...]}``; ``patterns`` is
        empty when the run folders are not at hand.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    factor = factor_name(ds)
    n = PAPER_NUMBERS[factor]
    return {"global": global_figure(ds, folder / f"fig{n['global']}_global", split_strain),
            "band": band_figure(ds, folder / f"fig{n['band']}_band_void_ratio"),
            "patterns": patterns_figure(ds, folder / f"fig{n['patterns']}_patterns", run_folder)}
