"""Synthetic specimens and prescribed shear bands with known answers (tests, benchmarks, docs).

Nothing here is physics: positions come from a jittered triangular lattice and
motions from prescribed kinematics, so that every measured quantity has an
exact expected value.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dembench.frame import Frame
from dembench.geometry import ShapeTable, pentagon_shape_table
from ._common import MeasureError, as_points, check_scalar
from .trajectory import Shapes


def pentagon_shapes(n_shapes: int = 16, diameter: float = 1e-3, size_spread: float = 0.15,
                    max_aspect: float = 1.3, irregularity: float = 0.15, seed: int = 0) -> ShapeTable:
    """A table of random convex pentagons of mean equivalent diameter ~``diameter`` (m).

    ``geometry.pentagon_shape_table`` with aspect ratios uniform in [1, max_aspect).
    """
    check_scalar(n_shapes, "n_shapes", 1, integer=True)
    check_scalar(diameter, "diameter", 0.0, low_inclusive=False)
    check_scalar(size_spread, "size_spread", 0.0, 0.5)
    check_scalar(max_aspect, "max_aspect", 1.0)
    return pentagon_shape_table(n_shapes, diameter, aspect_ratio=(1.0, max_aspect),
                                rng=np.random.default_rng(seed), irregularity=irregularity,
                                size_spread=size_spread)


def pentagon_packing(n_particles: int, diameter: float = 1e-3, height_to_width: float = 2.2,
                     spacing: float = 1.18, jitter: float = 0.05, n_shapes: int = 16, seed: int = 0,
                     resolve_rounds: int = 10):
    """Random-orientation pentagons on a jittered triangular lattice.

    Parameters
    ----------
    n_particles : int, >= 3
    diameter : float, m -- mean equivalent diameter
    height_to_width : float -- specimen aspect (the paper's 2.2)
    spacing : float -- lattice spacing in diameters (1.18 gives a dense-ish
        arrangement, void ratio ~0.4, overlaps rare and shallow)
    jitter : float -- uniform position jitter, in diameters
    n_shapes : int
    seed : int
    resolve_rounds : int -- rounds of re-drawing the orientation of one particle
        of every overlapping pair; a few pairs may still overlap afterwards

    Returns
    -------
    (Shapes, positions (N, 2) m, angles (N,) rad)
    """
    n = check_scalar(n_particles, "n_particles", 3, integer=True)
    check_scalar(height_to_width, "height_to_width", 0.0, low_inclusive=False)
    check_scalar(spacing, "spacing", 0.0, low_inclusive=False)
    rng = np.random.default_rng(seed)
    table = pentagon_shapes(n_shapes, diameter, seed=seed)
    # spacing relative to the drawn shapes, so the packing density does not depend on the seed
    a = spacing * float(np.mean(table.equivalent_diameter))
    n_cols = max(2, int(round(np.sqrt(n * np.sqrt(3.0) / (2.0 * height_to_width)))))
    n_rows = int(np.ceil(n / n_cols))
    j, i = np.divmod(np.arange(n), n_cols)
    pos = np.column_stack([a * (i + 0.5 * (j % 2)), a * np.sqrt(3.0) / 2.0 * j])
    pos += rng.uniform(-jitter, jitter, pos.shape) * diameter
    angles = rng.uniform(0.0, 2.0 * np.pi, n)
    si = rng.integers(0, table.n_shapes, n)
    del n_rows
    shapes = Shapes.from_table(table, si)
    for _ in range(resolve_rounds):
        bad = _overlapping(shapes, pos, angles)
        if bad.size == 0:
            break
        angles[bad] = rng.uniform(0.0, 2.0 * np.pi, bad.size)
    return shapes, pos, angles


def _overlapping(shapes, pos, angles):
    """Higher id of every overlapping pair (one particle per pair is re-oriented)."""
    import shapely

    from dembench.geometry import world_vertices

    v = world_vertices(shapes.local_vertices, shapes.n_vertices, shapes.shape_index, pos, angles)
    nv = shapes.n_vertices[shapes.shape_index]
    geoms = np.empty(pos.shape[0], dtype=object)
    for k in np.unique(nv):
        sel = np.flatnonzero(nv == k)
        geoms[sel] = shapely.polygons(v[sel, :k])
    left, right = shapely.STRtree(geoms).query(geoms, predicate="overlaps")
    keep = left < right
    return np.unique(right[keep])


def band_frame(centre, angle: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre, unit tangent t = (cos a, sin a) and normal n = (-sin a, cos a) of a band."""
    c = np.asarray(centre, dtype=np.float64)
    t = np.array([np.cos(angle), np.sin(angle)])
    return c, t, np.array([-t[1], t[0]])


def band_profile(points, centre, angle: float, width: float) -> np.ndarray:
    """(s / width + 1/2) clipped to [0, 1], minus 1/2: -1/2 on one side, +1/2 on the other."""
    p = as_points(points, "points")
    check_scalar(width, "width", 0.0, low_inclusive=False)
    c, _, nrm = band_frame(centre, angle)
    s = (p - c) @ nrm
    return np.clip(s / width + 0.5, 0.0, 1.0) - 0.5


def band_displacement(points, centre, angle: float, width: float, slip: float) -> np.ndarray:
    """Displacement of simple shear in a band: the two sides slide by ``slip`` (m) along t.

    Inside the band (|s| < width/2) the shear strain is slip / width; the
    centreline does not move.
    """
    _, t, _ = band_frame(centre, angle)
    return slip * band_profile(points, centre, angle, width)[:, None] * t


def band_rotation(points, centre, angle: float, width: float, slip: float) -> np.ndarray:
    """Continuum rotation of simple shear ``v = g (n.x) t``: -g/2 inside the band, rad.

    Outside the band the rotation is 0 (rigid translation).
    """
    p = band_profile(points, centre, angle, width)
    inside = np.abs(p) < 0.5
    return np.where(inside, -0.5 * slip / width, 0.0)


def oscillating_slip(times, mean_rate: float, amplitude: float = 0.5, period: float = 1.0):
    """Slip s(t) and slip rate for a rate ``mean_rate (1 + amplitude sin(2 pi t / period))``."""
    t = np.asarray(times, dtype=np.float64)
    w = 2.0 * np.pi / period
    slip = mean_rate * (t + amplitude / w * (1.0 - np.cos(w * t)))
    rate = mean_rate * (1.0 + amplitude * np.sin(w * t))
    return slip, rate


def shear_band_frames(positions, angles, centre, angle: float, width: float, times,
                      mean_rate: float, amplitude: float = 0.5, period: float | None = None):
    """Frames of a band shearing at an oscillating slip rate; positions integrated exactly.

    Particles keep their distance s to the centreline, so the exact
    accumulated shear strain inside the band at time t is slip(t) / width.

    Returns
    -------
    list of :class:`Frame` with positions, angles (continuum rotation added),
    velocities and spins.
    """
    X = as_points(positions, "positions")
    a0 = np.asarray(angles, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    if period is None:
        period = float(t[-1] - t[0]) if t.size > 1 else 1.0
    slip, rate = oscillating_slip(t, mean_rate, amplitude, period)
    prof = band_profile(X, centre, angle, width)
    _, tv, _ = band_frame(centre, angle)
    inside = np.abs(prof) < 0.5
    frames = []
    for k in range(t.size):
        frames.append(Frame(
            time=float(t[k]),
            positions=X + slip[k] * prof[:, None] * tv,
            angles=a0 + np.where(inside, -0.5 * slip[k] / width, 0.0),
            velocities=rate[k] * prof[:, None] * tv,
            spins=np.where(inside, -0.5 * rate[k] / width, 0.0),
        ))
    return frames


def x_band_displacement(points, centre, angle: float, width: float, slip: float) -> np.ndarray:
    """Two conjugate bands at +-``angle`` through ``centre`` with opposite shear senses, summed."""
    if not 0.0 < angle < np.pi / 2:
        raise MeasureError(f"angle: {angle} must be in (0, pi/2) rad")
    return (band_displacement(points, centre, angle, width, slip)
            + band_displacement(points, centre, np.pi - angle, width, slip))


def conjugate_x(points, centre, angle: float, width: float, slip: float):
    """Displacement (P, 2) and rotation (P,) of an X of conjugate bands as in axial compression.

    Band 1 runs at ``angle`` (rad, in (0, pi/2)), band 2 at ``pi - angle``, both
    through ``centre`` and ``width`` wide; each slips by ``slip`` (m) in the
    sense that shortens the specimen along y (band 1 with engineering shear
    -slip / width in its own frame, band 2 with +slip / width), so particles in
    the two bands turn in opposite senses (+-slip / (2 width)), as in a
    biaxial test. In the crossing both act.
    """
    if not 0.0 < angle < np.pi / 2:
        raise MeasureError(f"angle: {angle} must be in (0, pi/2) rad")
    p = as_points(points, "points")
    u = (band_displacement(p, centre, angle, width, -slip)
         + band_displacement(p, centre, np.pi - angle, width, slip))
    rot = (band_rotation(p, centre, angle, width, -slip)
           + band_rotation(p, centre, np.pi - angle, width, slip))
    return u, rot


def rectangle_outline(lower, upper, spacing: float) -> np.ndarray:
    """Counter-clockwise rectangle outline sampled every ``spacing`` (m), so it can be deformed."""
    (x0, y0), (x1, y1) = np.asarray(lower, float), np.asarray(upper, float)
    check_scalar(spacing, "spacing", 0.0, low_inclusive=False)
    nx = max(1, int(np.ceil((x1 - x0) / spacing)))
    ny = max(1, int(np.ceil((y1 - y0) / spacing)))
    sx = np.linspace(x0, x1, nx + 1)[:-1]
    sy = np.linspace(y0, y1, ny + 1)[:-1]
    return np.vstack([np.column_stack([sx, np.full(nx, y0)]),
                      np.column_stack([np.full(ny, x1), sy]),
                      np.column_stack([x1 - (sx - x0), np.full(nx, y1)]),
                      np.column_stack([np.full(ny, x0), y1 - (sy - y0)])])


def particle_outline(shapes: Shapes, positions, angles, spacing: float) -> np.ndarray:
    """The bounding rectangle of all particle vertices, sampled every ``spacing`` (m)."""
    from dembench.geometry import world_vertices

    v = world_vertices(shapes.local_vertices, shapes.n_vertices, shapes.shape_index,
                       np.asarray(positions, float), np.asarray(angles, float))
    nv = shapes.n_vertices[shapes.shape_index]
    pts = np.concatenate([v[i, :nv[i]] for i in range(v.shape[0])])
    return rectangle_outline(pts.min(axis=0), pts.max(axis=0), spacing)


def thin_band(shapes: Shapes, positions, angles, centre, angle: float, width: float,
              removal: float, seed: int = 0):
    """Remove a fraction ``removal`` of the particles whose centroid lies in a band.

    Gives a band whose void ratio is higher than the remainder's by
    construction: with the lattice's void ratio e0 and no overlaps, the band's
    is about (1 + e0) / (1 - removal) - 1.

    Returns
    -------
    (Shapes, positions, angles, in_band (N,) bool) of the kept particles.
    """
    check_scalar(removal, "removal", 0.0, 1.0, high_inclusive=False)
    x = as_points(positions, "positions")
    rng = np.random.default_rng(seed)
    inside = np.abs(band_profile(x, centre, angle, width)) < 0.5
    drop = inside & (rng.random(x.shape[0]) < removal)
    keep = ~drop
    sh = Shapes(shapes.shape_index[keep], shapes.local_vertices, shapes.n_vertices, shapes.shape_area)
    return sh, x[keep].copy(), np.asarray(angles, float)[keep].copy(), inside[keep]


def write_run(path, shapes: Shapes, frames, axial_strain=None):
    """Write synthetic frames as a run directory (``trajectory.nc`` and ``global.nc``).

    ``frames``: :class:`Frame` objects with ``boundary`` (``step`` defaults to the
    frame's position, missing contact overlaps to zero); ``axial_strain`` (F,)
    goes into ``global.nc`` (default zeros). Returns the directory.
    """
    from pathlib import Path

    from dembench.io import SeriesWriter, TrajectoryWriter

    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    frames = list(frames)
    static = dict(shape_index=shapes.shape_index, local_vertices=shapes.local_vertices,
                  n_vertices=shapes.n_vertices, shape_area=shapes.shape_area,
                  initial_position=frames[0].positions, initial_angle=frames[0].angles)
    fields = ["boundary"] + (["velocities"] if all(f.velocities is not None for f in frames) else []) \
        + (["spins"] if all(f.spins is not None for f in frames) else []) \
        + (["contacts"] if all(f.has_contacts for f in frames) else [])
    eps = np.zeros(len(frames)) if axial_strain is None else np.asarray(axial_strain, float)
    units = {"axial_strain": ("1", "axial strain (synthetic, prescribed)")}
    with TrajectoryWriter.create(path / "trajectory.nc", static, fields=fields, overwrite=True) as tw, \
            SeriesWriter.create(path / "global.nc", units, overwrite=True) as sw:
        for k, f in enumerate(frames):
            stored = replace(f, step=k if f.step is None else f.step)
            if "contacts" in fields and f.contact_overlap is None:
                stored.contact_overlap = np.zeros(f.contact_i.shape[0])
            tw.append(stored)
            sw.append(dict(step=k, time=f.time, axial_strain=eps[k]))
    return path
