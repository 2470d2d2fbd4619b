"""Local coordination, fabric tensors, Love-Weber stress and rotation statistics.

Selections are boolean arrays (particles or contacts inside a mask), so each
function works for the whole specimen as well as for a band.

Fabric tensors are normalised, ``F = <n (x) n>`` (trace 1). For a density of
directions ``E(theta) = (1 + a cos 2(theta - theta_a)) / (2 pi)`` the anisotropy
is ``a = 2 (f1 - f2)`` and ``theta_a`` the major principal direction; that is
what ``anisotropy`` and ``anisotropy_direction`` report.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ._common import MeasureError, as_bool, as_index, as_points, as_vector, check_scalar, da, tensor_da


def _anisotropy(F):
    fxx, fyy, fxy = F[0, 0], F[1, 1], 0.5 * (F[0, 1] + F[1, 0])
    diff = np.sqrt((fxx - fyy) ** 2 + 4.0 * fxy ** 2)
    tr = fxx + fyy
    a = 2.0 * diff / tr if tr > 0 else np.nan
    ang = 0.5 * np.arctan2(2.0 * fxy, fxx - fyy)
    return a, ang


def _fabric_dataset(F, count, kind):
    a, ang = _anisotropy(F) if count else (np.nan, np.nan)
    return xr.Dataset({
        "tensor": tensor_da(F, (), "1", f"{kind} fabric tensor <n n>"),
        "anisotropy": da(a, (), "1", f"{kind} fabric anisotropy 2 (f1 - f2)"),
        "anisotropy_direction": da(ang, (), "rad", f"major principal direction of the {kind} fabric"),
        "count": da(count, (), "1", f"number of {kind} directions"),
    })


def contact_fabric(contact_normal, select=None, weights=None) -> xr.Dataset:
    """Contact-normal fabric ``F = sum w n (x) n / sum w`` of the selected contacts.

    Parameters
    ----------
    contact_normal : (C, 2) array of unit normals
    select : (C,) bool array, optional (default all)
    weights : (C,) array, optional -- e.g. normal-force magnitudes for a force fabric

    Returns
    -------
    xarray.Dataset with ``tensor`` (i, j), ``anisotropy``, ``anisotropy_direction`` rad, ``count``.
    """
    n = as_points(contact_normal, "contact_normal")
    sel = np.ones(n.shape[0], dtype=bool) if select is None else as_bool(select, "select", n.shape[0])
    w = np.ones(n.shape[0]) if weights is None else as_vector(weights, "weights", n.shape[0])
    norm = np.hypot(n[:, 0], n[:, 1])
    if np.any(np.abs(norm[sel] - 1.0) > 1e-6):
        raise MeasureError("contact_normal: selected normals must be unit vectors")
    ns, ws = n[sel], w[sel]
    wsum = ws.sum()
    F = np.einsum("c,ci,cj->ij", ws, ns, ns) / wsum if wsum > 0 else np.full((2, 2), np.nan)
    return _fabric_dataset(F, int(sel.sum()), "contact-normal")


def shape_long_axes(local_vertices, n_vertices) -> xr.Dataset:
    """Body-frame long-axis angle and elongation of each shape from its second moments of area.

    Returns ``axis_angle`` (shape) rad and ``elongation`` = 1 - I_min / I_max of
    the centroidal second-moment tensor (0 for shapes with isotropic inertia,
    such as regular polygons, whose long axis is undefined).
    """
    lv = np.asarray(local_vertices, dtype=np.float64)
    nv = np.asarray(n_vertices, dtype=np.int64)
    if lv.ndim != 3 or lv.shape[2] != 2 or nv.shape != (lv.shape[0],):
        raise MeasureError(f"local_vertices: expected (S, V, 2) with n_vertices (S,), got {lv.shape}, {nv.shape}")
    ang = np.zeros(lv.shape[0])
    elong = np.zeros(lv.shape[0])
    for s in range(lv.shape[0]):
        v = lv[s, :nv[s]]
        x, y = v[:, 0], v[:, 1]
        xn, yn = np.roll(x, -1), np.roll(y, -1)
        cr = x * yn - xn * y
        A = 0.5 * cr.sum()
        cx = np.sum((x + xn) * cr) / (6 * A)
        cy = np.sum((y + yn) * cr) / (6 * A)
        x, y, xn, yn = x - cx, y - cy, xn - cx, yn - cy
        cr = x * yn - xn * y
        # second moments integral x^2, y^2, xy over the polygon
        sxx = np.sum(cr * (x * x + x * xn + xn * xn)) / 12.0
        syy = np.sum(cr * (y * y + y * yn + yn * yn)) / 12.0
        sxy = np.sum(cr * (2 * x * y + x * yn + xn * y + 2 * xn * yn)) / 24.0
        M = np.array([[sxx, sxy], [sxy, syy]])
        w, vec = np.linalg.eigh(M)
        ang[s] = np.arctan2(vec[1, 1], vec[0, 1])
        elong[s] = 1.0 - w[0] / w[1]
    return xr.Dataset({
        "axis_angle": da(ang, ("shape",), "rad", "body-frame direction of the long axis"),
        "elongation": da(elong, ("shape",), "1", "1 - I_min / I_max of the second moments of area"),
    })


def orientation_fabric(angles, shape_index, local_vertices, n_vertices, select=None,
                       min_elongation: float = 1e-6) -> xr.Dataset:
    """Particle-orientation fabric ``<m (x) m>`` of the long axes m of the selected particles.

    Particles whose shape has isotropic second moments (elongation below
    ``min_elongation``) have no long axis and are left out; ``count`` reports
    how many were used and attribute ``n_isotropic`` how many were left out.

    Parameters
    ----------
    angles : (N,) rad
    shape_index : (N,) int
    local_vertices : (S, V, 2), n_vertices : (S,)
    select : (N,) bool, optional
    min_elongation : float in [0, 1)
    """
    a = as_vector(angles, "angles")
    si = as_index(shape_index, "shape_index", np.asarray(n_vertices).shape[0])
    if si.shape[0] != a.shape[0]:
        raise MeasureError(f"shape_index: expected {a.shape[0]} values, got {si.shape[0]}")
    sel = np.ones(a.shape[0], dtype=bool) if select is None else as_bool(select, "select", a.shape[0])
    check_scalar(min_elongation, "min_elongation", 0.0, 1.0, high_inclusive=False)
    axes = shape_long_axes(local_vertices, n_vertices)
    elong = axes["elongation"].values[si]
    use = sel & (elong >= min_elongation)
    phi = a[use] + axes["axis_angle"].values[si[use]]
    m = np.column_stack([np.cos(phi), np.sin(phi)])
    F = m.T @ m / m.shape[0] if m.shape[0] else np.full((2, 2), np.nan)
    ds = _fabric_dataset(F, int(use.sum()), "particle-orientation")
    ds.attrs["n_isotropic"] = int((sel & ~use).sum())
    return ds


def coordination_number(contact_i, contact_j, select, include_walls: bool = False,
                        rattler_max: int = 1) -> xr.Dataset:
    """Coordination numbers of the selected particles.

    Each contact counts once for each selected particle taking part in it.

    Parameters
    ----------
    contact_i, contact_j : (C,) int arrays (``contact_j < 0`` for walls)
    select : (N,) bool array -- particles inside the mask
    include_walls : bool
        Count wall contacts of the selected particles.
    rattler_max : int, >= 0
        Particles with at most this many contacts are rattlers, excluded
        from the mechanical coordination number.

    Returns
    -------
    xarray.Dataset with ``coordination`` (contacts per particle),
    ``mechanical_coordination`` (rattlers excluded), ``n_particles``, ``n_rattlers``.
    """
    sel = np.asarray(select)
    if sel.dtype != np.bool_ or sel.ndim != 1:
        raise MeasureError(f"select: expected a 1-d boolean array, got {sel.dtype} {sel.shape}")
    n = sel.shape[0]
    ci = np.asarray(contact_i, dtype=np.int64)
    cj = np.asarray(contact_j, dtype=np.int64)
    if ci.shape != cj.shape or ci.ndim != 1:
        raise MeasureError(f"contact_i, contact_j: expected equal (C,) shapes, got {ci.shape}, {cj.shape}")
    if ci.size and (ci.min() < 0 or ci.max() >= n or cj.max() >= n):
        raise MeasureError(f"contact_i: particle ids must be in [0, {n - 1}] (walls only in contact_j)")
    check_scalar(rattler_max, "rattler_max", 0, integer=True)
    wall = cj < 0
    counted_i = ci if include_walls else ci[~wall]
    count = np.bincount(counted_i, minlength=n) + np.bincount(cj[~wall], minlength=n)
    c_sel = count[sel]
    np_ = int(sel.sum())
    z = c_sel.sum() / np_ if np_ else np.nan
    mech = c_sel > rattler_max
    zm = c_sel[mech].sum() / mech.sum() if mech.sum() else np.nan
    return xr.Dataset({
        "coordination": da(z, (), "1", "mean contacts per particle"),
        "mechanical_coordination": da(zm, (), "1", "mean contacts per non-rattler particle"),
        "n_particles": da(np_, (), "1", "selected particles"),
        "n_rattlers": da(int((~mech).sum()), (), "1", f"particles with <= {rattler_max} contacts"),
    })


def love_weber_stress(contact_i, contact_j, contact_force, positions, area: float,
                      select=None) -> xr.Dataset:
    """Love-Weber stress ``sigma = (1/A) sum_c f_c (x) l_c`` over the selected contacts.

    ``f_c`` is the force exerted by i on j and ``l_c`` the branch vector from
    the centroid of i to that of j (docs/data-model.md); with these
    conventions compression is positive. Wall contacts are always excluded
    (walls have their own boundary-stress measure).

    Parameters
    ----------
    contact_i, contact_j : (C,) int arrays
    contact_force : (C, 2) array, N/m
    positions : (N, 2) array, m
    area : float, m^2, > 0 -- area of the region (e.g. the mask area)
    select : (C,) bool array, optional -- e.g. contacts whose point is inside the mask

    Returns
    -------
    xarray.Dataset with ``stress`` (i, j) Pa, ``mean_stress`` p = tr/2,
    ``deviatoric_stress`` q = (s1 - s2)/2, ``principal_angle`` (major, rad),
    ``stress_ratio`` s1/s2, ``count``.
    """
    x = as_points(positions, "positions")
    ci = np.asarray(contact_i, dtype=np.int64)
    cj = np.asarray(contact_j, dtype=np.int64)
    f = as_points(contact_force, "contact_force")
    if ci.shape != (f.shape[0],) or cj.shape != (f.shape[0],):
        raise MeasureError(f"contact_i, contact_j: expected ({f.shape[0]},) like contact_force")
    check_scalar(area, "area", 0.0, low_inclusive=False)
    sel = np.ones(f.shape[0], dtype=bool) if select is None else as_bool(select, "select", f.shape[0])
    sel = sel & (cj >= 0)
    if sel.any() and (ci[sel].max() >= x.shape[0] or cj[sel].max() >= x.shape[0] or ci[sel].min() < 0):
        raise MeasureError(f"contact_i: particle ids must be in [0, {x.shape[0] - 1}]")
    l = x[cj[sel]] - x[ci[sel]]
    s = np.einsum("ci,cj->ij", f[sel], l) / area
    sym = 0.5 * (s + s.T)
    p = 0.5 * np.trace(sym)
    q = 0.5 * np.sqrt((sym[0, 0] - sym[1, 1]) ** 2 + 4 * sym[0, 1] ** 2)
    ang = 0.5 * np.arctan2(2 * sym[0, 1], sym[0, 0] - sym[1, 1])
    ratio = (p + q) / (p - q) if p - q > 0 else np.nan
    return xr.Dataset({
        "stress": tensor_da(s, (), "Pa", "Love-Weber stress (compression positive)"),
        "mean_stress": da(p, (), "Pa", "mean stress (s1 + s2) / 2"),
        "deviatoric_stress": da(q, (), "Pa", "deviatoric stress (s1 - s2) / 2"),
        "principal_angle": da(ang, (), "rad", "direction of the major principal stress"),
        "stress_ratio": da(ratio, (), "1", "principal stress ratio s1 / s2"),
        "count": da(int(sel.sum()), (), "1", "contacts used"),
    })


def rotation_statistics(rotation, select=None) -> xr.Dataset:
    """Mean, standard deviation, mean absolute value and quartiles of particle rotations, rad."""
    r = as_vector(rotation, "rotation")
    sel = np.ones(r.shape[0], dtype=bool) if select is None else as_bool(select, "select", r.shape[0])
    v = r[sel]
    if v.size == 0:
        vals = dict(mean=np.nan, std=np.nan, mean_abs=np.nan, q25=np.nan, median=np.nan, q75=np.nan)
    else:
        q = np.percentile(v, [25, 50, 75])
        vals = dict(mean=v.mean(), std=v.std(), mean_abs=np.abs(v).mean(), q25=q[0], median=q[1], q75=q[2])
    return xr.Dataset({f"rotation_{k}": da(val, (), "rad", f"{k} of particle rotation")
                       for k, val in vals.items()} | {"count": da(int(v.size), (), "1", "particles")})
