"""The biaxial-test figure: the paper's Fig. 5 for one specimen and the deformed specimen.

Left column: stress ratio sigma1 / sigma3 and volumetric strain (compression
positive, as in the paper; dilation is negative) against axial strain, in %.
Right: the last frame, particles coloured by their rotation since the start of
shearing (the paper's Fig. 1b), with the specimen outline.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry import world_vertices
from .figures import draw_particles


def _column(series, name):
    v = series[name]
    return np.asarray(getattr(v, "values", v), dtype=np.float64)


def biaxial_figure(series, frame: dict, static: dict, path, title: str | None = None,
                   reference_angle=None, dpi: int = 130) -> Path:
    """Write the figure to ``path`` (PNG, through a temporary name).

    Parameters
    ----------
    series : mapping (dict of arrays or an xarray Dataset such as ``open_series``)
        with ``axial_strain``, ``stress_ratio``, ``volumetric_strain`` per frame
    frame : frame dict of the state to draw (``position``, ``angle``, ``boundary``)
    static : static dict (``local_vertices``, ``n_vertices``, ``shape_index``,
        and ``initial_angle`` as the rotation reference unless ``reference_angle``)
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    ea = 100.0 * _column(series, "axial_strain")
    ratio = _column(series, "stress_ratio")
    ev = 100.0 * _column(series, "volumetric_strain")

    fig = plt.figure(figsize=(11, 6.5))
    gs = fig.add_gridspec(2, 2, width_ratios=[1.25, 1])
    a1 = fig.add_subplot(gs[0, 0])
    a2 = fig.add_subplot(gs[1, 0], sharex=a1)
    a3 = fig.add_subplot(gs[:, 1])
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

    lv = np.asarray(static["local_vertices"], dtype=np.float64)
    nv = np.asarray(static["n_vertices"], dtype=np.int64)
    si = np.asarray(static["shape_index"], dtype=np.int64)
    angle = np.asarray(frame["angle"], dtype=np.float64)
    ref = reference_angle if reference_angle is not None else static.get("initial_angle", angle)
    rot = np.degrees(angle - np.asarray(ref, dtype=np.float64))
    wv = world_vertices(lv, nv, si, np.asarray(frame["position"], dtype=np.float64), angle)
    lim = max(1.0, float(np.percentile(np.abs(rot), 95)))
    draw_particles(a3, wv, nv[si], rot, vmin=-lim, vmax=lim,
                   label="rotation since the start of shearing (deg)",
                   linewidth=0.1 if si.size > 2000 else 0.2)
    if frame.get("boundary") is not None:
        b = np.asarray(frame["boundary"], dtype=np.float64)
        a3.plot(np.r_[b[:, 0], b[:1, 0]], np.r_[b[:, 1], b[:1, 1]], color="k", lw=0.8)
    a3.set_xlabel("x (m)")
    a3.set_ylabel("y (m)")
    eps = ea[-1] if ea.size else float("nan")
    a3.set_title(f"{si.size} particles at axial strain {eps:.1f} %")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    tmp.replace(path)
    return path
