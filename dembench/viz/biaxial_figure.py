"""The biaxial-test figure: the paper's Fig. 5 for one specimen and the deformed specimen.

Left column: stress ratio sigma1 / sigma3 and volumetric strain (compression
positive, as in the paper; dilation is negative) against axial strain, in %.
Right: the last frame, particles coloured by their rotation since the start of
shearing (the paper's Fig. 1b), with the specimen outline.

With the run's local measures (``local``, from the run analysis) a middle
column is added: the void ratios of the specimen, the band (the masks' union)
and the remainder against axial strain, and the paper's Fig. 6, the band void
ratio against the band's accumulated local shear strain; the right panel then
shows the masks and the detected band lines on the deformed specimen (the
paper's Fig. 9).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..frame import Frame
from ..geometry import world_vertices
from .figures import draw_particles


def _column(series, name):
    v = series[name]
    return np.asarray(getattr(v, "values", v), dtype=np.float64)


def biaxial_figure(series, frame: Frame, static: dict, path, title: str | None = None,
                   reference_angle=None, dpi: int = 130, local=None) -> Path:
    """Write the figure to ``path`` (PNG, through a temporary name).

    Parameters
    ----------
    series : mapping (dict of arrays or an xarray Dataset such as ``open_series``)
        with ``axial_strain``, ``stress_ratio``, ``volumetric_strain`` per frame
    frame : Frame of the state to draw (``positions``, ``angles``, ``boundary``)
    static : static dict (``local_vertices``, ``n_vertices``, ``shape_index``,
        and ``initial_angle`` as the rotation reference unless ``reference_angle``)
    local : the run's local Dataset (local.nc), optional: adds the local panels;
        ``frame`` must then be its last frame
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    ea = 100.0 * _column(series, "axial_strain")
    ratio = _column(series, "stress_ratio")
    ev = 100.0 * _column(series, "volumetric_strain")

    if local is None:
        fig = plt.figure(figsize=(11, 6.5))
        gs = fig.add_gridspec(2, 2, width_ratios=[1.25, 1])
    else:
        fig = plt.figure(figsize=(16, 7.5))
        gs = fig.add_gridspec(2, 3, width_ratios=[1.1, 1.1, 1])
    a1 = fig.add_subplot(gs[0, 0])
    a2 = fig.add_subplot(gs[1, 0], sharex=a1)
    a3 = fig.add_subplot(gs[:, -1])
    a1.plot(ea, ratio, color="C0", lw=1.3)
    a1.set_ylabel(r"stress ratio $\sigma_1/\sigma_3$")
    a1.grid(alpha=0.3)
    if np.any(np.isfinite(ratio)):
        k = int(np.nanargmax(ratio))
        a1.plot(ea[k], ratio[k], "o", color="C3", ms=4, label=f"peak {ratio[k]:.2f}")
        a1.legend(loc="lower right", frameon=False)
    a2.plot(ea, ev, color="C1", lw=1.3)
    a2.axhline(0.0, color="0.5", lw=0.6)
    a2.set_xlabel("axial strain (%)")
    a2.set_ylabel("volumetric strain (%)\n(compression +, dilation -)")
    a2.grid(alpha=0.3)

    n = draw_specimen(a3, frame, static, reference_angle=reference_angle, local=local)
    if local is not None:
        _local_panels(fig, gs, series, local, ea)
    a3.set_xlabel("x (m)")
    a3.set_ylabel("y (m)")
    eps = ea[-1] if ea.size else float("nan")
    a3.set_title(f"{n} particles at axial strain {eps:.1f} %")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path, dpi)


def rotation_scale(rotation) -> float:
    """The +- limit (deg) of the rotation colours: the 95th percentile of |rotation|, >= 1 deg."""
    return max(1.0, float(np.percentile(np.abs(rotation), 95)))


def draw_specimen(ax, frame: Frame, static: dict, reference_angle=None, local=None,
                  colorbar: bool = True, rotation_limit: float | None = None) -> int:
    """Draw one frame on ``ax``: particles coloured by rotation, the outline, and the masks.

    Parameters
    ----------
    frame : Frame (``positions`` (N, 2) m, ``angles`` (N,) rad, optional ``boundary``)
    static : static dict (``local_vertices``, ``n_vertices``, ``shape_index``, and
        ``initial_angle`` as the rotation reference unless ``reference_angle`` (N,) rad)
    local : the run's local Dataset (local.nc), optional: its last frame's masks
        (gold, labelled) and detected band lines (green, with their inclination)
        are drawn on top, the paper's Fig. 9; ``frame`` should be that frame
    colorbar : add the rotation's colour bar (deg)
    rotation_limit : deg, the colour scale's +- limit; default the 95th percentile of
        |rotation| (at least 1 deg)

    Returns
    -------
    int
        The number of particles drawn.
    """
    from matplotlib.patches import Polygon

    lv = np.asarray(static["local_vertices"], dtype=np.float64)
    nv = np.asarray(static["n_vertices"], dtype=np.int64)
    si = np.asarray(static["shape_index"], dtype=np.int64)
    angle = np.asarray(frame.angles, dtype=np.float64)
    ref = reference_angle if reference_angle is not None else static.get("initial_angle", angle)
    rot = np.degrees(angle - np.asarray(ref, dtype=np.float64))
    wv = world_vertices(lv, nv, si, np.asarray(frame.positions, dtype=np.float64), angle)
    lim = rotation_limit if rotation_limit is not None else rotation_scale(rot)
    draw_particles(ax, wv, nv[si], rot, vmin=-lim, vmax=lim, colorbar=colorbar,
                   label="rotation since the start of shearing (deg)",
                   linewidth=0.1 if si.size > 2000 else 0.2)
    if frame.boundary is not None:
        b = np.asarray(frame.boundary, dtype=np.float64)
        ax.plot(np.r_[b[:, 0], b[:1, 0]], np.r_[b[:, 1], b[:1, 1]], color="k", lw=0.8)
    if local is not None and "mask_vertices" in local:
        for j, p in enumerate(local["mask_vertices"].values[-1]):
            p = p[np.all(np.isfinite(p), axis=1)]
            if len(p) < 3:
                continue
            ax.add_patch(Polygon(p, closed=True, facecolor="gold", edgecolor="darkorange",
                                 alpha=0.45, lw=1.0))
            c = p.mean(axis=0)
            ax.text(c[0], c[1], str(local["mask"].values[j]), fontsize=7, ha="center", va="center")
    if local is not None and local.sizes.get("band", 0):
        for k, b in enumerate(local["band"].values):
            s, e = local["band_start"].values[-1, k], local["band_end"].values[-1, k]
            if np.all(np.isfinite([s, e])):
                ax.plot([s[0], e[0]], [s[1], e[1]], color="green", lw=1.0, ls="--")
                ax.text(e[0], e[1], f"{b}: {local['band_inclination'].values[-1, k]:.0f} deg",
                        color="green", fontsize=8)
    return int(si.size)


def _save(fig, path, dpi):
    import matplotlib.pyplot as plt

    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    tmp.replace(path)
    return path


def _local_panels(fig, gs, series, local, ea):
    """Void ratios vs axial strain and the paper's Fig. 6."""
    b1 = fig.add_subplot(gs[0, 1])
    b2 = fig.add_subplot(gs[1, 1])
    eps = 100.0 * np.asarray(local["axial_strain"].values, dtype=np.float64)
    e_glob = _column(series, "void_ratio") if "void_ratio" in series else np.asarray(local["e"].values)
    b1.plot(ea if e_glob.size == ea.size else eps, e_glob, color="k", lw=1.3, label="specimen e")
    if "e_s" in local:
        b1.plot(eps, local["e_s"].values, color="C3", lw=1.3, label="band e_s (masks)")
        b1.plot(eps, local["e_r"].values, color="C0", lw=1.0, label="remainder e_r")
        for k, b in enumerate(local["band"].values):
            if "band_void_ratio" in local:
                b1.plot(eps, local["band_void_ratio"].sel(band=b).values, lw=0.7, ls=":",
                        color=f"C{4 + k}", label=f"band {b}")
        g = local["gamma_s"].values
        b2.plot(g, local["e_s"].values, color="C3", lw=1.3, label="band union")
        if "band_void_ratio" in local:
            for k, b in enumerate(local["band"].values):
                b2.plot(np.abs(local["band_gamma"].sel(band=b).values),
                        local["band_void_ratio"].sel(band=b).values, lw=0.8, color=f"C{4 + k}",
                        label=f"band {b}")
        b2.plot(g, local["e"].values, color="k", lw=1.0, ls="--", label="specimen e")
        b2.legend(frameon=False, fontsize=8)
    else:
        b2.text(0.5, 0.5, "no mask: " + str(local.attrs.get("notes", "")), transform=b2.transAxes,
                ha="center", va="center", wrap=True, fontsize=8)
    b1.set_ylabel("void ratio")
    b1.set_xlabel("axial strain (%)")
    b1.grid(alpha=0.3)
    b1.legend(frameon=False, fontsize=8)
    b2.set_xlabel("accumulated local shear strain of the band")
    b2.set_ylabel("void ratio (paper's Fig. 6)")
    b2.grid(alpha=0.3)


def run_figure(path, trajectory, series, local, title: str | None = None) -> Path:
    """The figure of an analysed run from its open Datasets (trajectory, global series, local)."""
    from dembench.io import read_frame, read_static

    static = read_static(trajectory)
    if series is not None:
        rows = {k: np.asarray(series[k].values) for k in series.data_vars}
    else:
        rows = {}
    eps = np.asarray(local["axial_strain"].values)
    rows.setdefault("axial_strain", eps)
    for k in ("stress_ratio", "volumetric_strain"):
        rows.setdefault(k, np.full(eps.shape, np.nan))
    return biaxial_figure(rows, read_frame(trajectory, -1), static, path, title=title, local=local)
