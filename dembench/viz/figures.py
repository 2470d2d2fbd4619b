"""Matplotlib figures of particle configurations and time series."""

from __future__ import annotations

import numpy as np


def draw_particles(ax, world_vertices, n_vertices, values=None, cmap="coolwarm", vmin=None,
                   vmax=None, label=None, edgecolor="k", linewidth=0.2, colorbar=True):
    """Draw polygons on ``ax``, filled by ``values`` (N,) through ``cmap``.

    Parameters
    ----------
    world_vertices : (N, V, 2) m
    n_vertices : (N,) vertex count of each particle
    values : (N,) optional colour values; a colour bar labelled ``label`` is added
        unless ``colorbar`` is false
    """
    from matplotlib.collections import PolyCollection

    polys = [world_vertices[i, : n_vertices[i]] for i in range(len(world_vertices))]
    pc = PolyCollection(polys, edgecolors=edgecolor, linewidths=linewidth, cmap=cmap)
    if values is not None:
        pc.set_array(np.asarray(values))
        pc.set_clim(vmin, vmax)
    else:
        pc.set_facecolor("0.75")
    ax.add_collection(pc)
    ax.set_aspect("equal")
    ax.autoscale_view()
    if values is not None and colorbar:
        ax.figure.colorbar(pc, ax=ax, label=label, shrink=0.8)
    return pc


def draw_walls(ax, points, normals, box, **kw):
    """Draw line walls clipped to ``box`` = (xmin, ymin, xmax, ymax), m."""
    kw = dict(dict(color="k", lw=1.5), **kw)
    xmin, ymin, xmax, ymax = box
    for p, n in zip(points, normals):
        t = np.array([-n[1], n[0]])
        # parameter range of p + s t inside the box
        lo, hi = -np.inf, np.inf
        for k, (a, b) in enumerate(((xmin, xmax), (ymin, ymax))):
            if abs(t[k]) < 1e-12:
                continue
            s1, s2 = sorted(((a - p[k]) / t[k], (b - p[k]) / t[k]))
            lo, hi = max(lo, s1), min(hi, s2)
        if lo < hi:
            ax.plot([p[0] + lo * t[0], p[0] + hi * t[0]], [p[1] + lo * t[1], p[1] + hi * t[1]],
                    **kw)
