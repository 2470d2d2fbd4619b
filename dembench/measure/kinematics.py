"""Velocity gradient from reference triangles or least-squares neighbourhoods.

For a triangle of particles 1, 2, 3 with centroids x_k and velocities v_k the
velocity field is taken as affine, which gives (the paper's eq. 1)

    L = [v2 - v1, v3 - v1] [x2 - x1, x3 - x1]^-1,

columns being the 2-vectors. ``D = (L + L^T)/2`` is the rate of deformation,
``W = (L - L^T)/2`` the spin. The same kernel applied to (reference positions,
current positions) instead of (positions, velocities) gives the deformation
gradient F of each triangle between two frames.

Rates follow the continuum sign conventions: extension positive, counter-
clockwise spin positive. Shear rates are *engineering* rates (the rate of change
of the angle between two material lines), so simple shear ``v_x = g y`` has a
shear rate g.
"""

from __future__ import annotations

import numba
import numpy as np
import xarray as xr
from scipy.spatial import cKDTree

from dembench._numba import JIT
from ._common import (MeasureError, as_index, as_points, as_vector, check_choice, check_scalar,
                      da, tensor_da)


@numba.njit(**JIT)
def _triangle_gradient(x, v, tri, out):
    """out[t] = [v_b - v_a, v_c - v_a] [x_b - x_a, x_c - x_a]^-1 ; NaN where singular."""
    for t in range(tri.shape[0]):
        a, b, c = tri[t, 0], tri[t, 1], tri[t, 2]
        dx1 = x[b, 0] - x[a, 0]
        dy1 = x[b, 1] - x[a, 1]
        dx2 = x[c, 0] - x[a, 0]
        dy2 = x[c, 1] - x[a, 1]
        du1 = v[b, 0] - v[a, 0]
        dv1 = v[b, 1] - v[a, 1]
        du2 = v[c, 0] - v[a, 0]
        dv2 = v[c, 1] - v[a, 1]
        det = dx1 * dy2 - dx2 * dy1
        if det == 0.0:
            out[t, 0, 0] = np.nan
            out[t, 0, 1] = np.nan
            out[t, 1, 0] = np.nan
            out[t, 1, 1] = np.nan
            continue
        inv = 1.0 / det
        out[t, 0, 0] = (du1 * dy2 - du2 * dy1) * inv
        out[t, 0, 1] = (du2 * dx1 - du1 * dx2) * inv
        out[t, 1, 0] = (dv1 * dy2 - dv2 * dy1) * inv
        out[t, 1, 1] = (dv2 * dx1 - dv1 * dx2) * inv


def _gradient_array(x, v, tri):
    out = np.empty((tri.shape[0], 2, 2))
    _triangle_gradient(x, v, tri, out)
    return out


def velocity_gradient(positions, velocities, triangles) -> xr.DataArray:
    """Velocity gradient of each reference triangle.

    Parameters
    ----------
    positions : (N, 2) array, m
        Particle centroids at the frame of evaluation.
    velocities : (N, 2) array, m/s
        Centroid velocities at the same frame (stored, or from
        :func:`finite_difference_velocities`).
    triangles : (T, 3) int array
        Particle ids; e.g. ``delaunay_triangles(positions).triangles``.

    Returns
    -------
    xarray.DataArray, dims (triangle, i, j), 1/s
        ``L[t, i, j] = d v_i / d x_j``. Degenerate (zero-area) triangles give NaN.
    """
    x = as_points(positions, "positions")
    v = as_points(velocities, "velocities", x.shape[0])
    tri = as_index(triangles, "triangles", x.shape[0], (3,))
    return tensor_da(_gradient_array(x, v, tri), ("triangle",), "1/s", "velocity gradient L = dv_i/dx_j")


def deformation_gradient(reference_positions, positions, triangles) -> xr.DataArray:
    """Deformation gradient F = dx/dX of each triangle between two frames.

    Parameters
    ----------
    reference_positions : (N, 2) array, m
    positions : (N, 2) array, m
    triangles : (T, 3) int array, built on the reference frame

    Returns
    -------
    xarray.DataArray, dims (triangle, i, j), dimensionless
    """
    X = as_points(reference_positions, "reference_positions")
    x = as_points(positions, "positions", X.shape[0])
    tri = as_index(triangles, "triangles", X.shape[0], (3,))
    return tensor_da(_gradient_array(X, x, tri), ("triangle",), "1", "deformation gradient F = dx_i/dX_j")


def _as_tensors(L, name):
    arr = np.asarray(L.values if isinstance(L, xr.DataArray) else L, dtype=np.float64)
    if arr.ndim < 2 or arr.shape[-2:] != (2, 2):
        raise MeasureError(f"{name}: expected shape (..., 2, 2), got {arr.shape}")
    return arr


def rate_measures(D, W=None):
    """Scalar rates of a (..., 2, 2) rate of deformation D (and spin W): numpy arrays.

    Returns (volumetric_rate, max_shear_rate, principal_angle, spin) where
    max_shear_rate = d1 - d2 (engineering), principal_angle is the direction of
    the major principal rate in (-pi/2, pi/2], spin is W_yx (NaN without W).
    """
    dxx, dyy, dxy = D[..., 0, 0], D[..., 1, 1], 0.5 * (D[..., 0, 1] + D[..., 1, 0])
    vol = dxx + dyy
    gmax = np.sqrt((dxx - dyy) ** 2 + 4.0 * dxy ** 2)
    theta = 0.5 * np.arctan2(2.0 * dxy, dxx - dyy)
    spin = W[..., 1, 0] if W is not None else np.full(vol.shape, np.nan)
    return vol, gmax, theta, spin


def slip_angle(D, spin):
    """Direction (rad, in (-pi/2, pi/2]) of the maximum-shear line that slips.

    Of the two conjugate maximum-shear directions, at +-45 deg from the major
    principal direction, the one returned is s such that L ~ g s (x) m with
    m = s rotated +90 deg has the observed spin (W_yx = -g/2): for simple shear
    ``v_x = g y`` it is the x axis (the band), not the y axis. Without spin
    (pure shear) the +45 deg one is returned.
    """
    _, _, theta, _ = rate_measures(D)
    cand = theta + np.pi / 4.0
    s = np.stack([np.cos(cand), np.sin(cand)], axis=-1)
    m = np.stack([-s[..., 1], s[..., 0]], axis=-1)
    g = 2.0 * np.einsum("...i,...ij,...j->...", s, D, m)
    flip = g * spin > 0.0
    ang = np.where(flip, theta - np.pi / 4.0, cand)
    return (ang + np.pi / 2.0) % np.pi - np.pi / 2.0


def decompose(L, dims=None) -> xr.Dataset:
    """Rate of deformation, spin and scalar rates of velocity gradients.

    Parameters
    ----------
    L : (..., 2, 2) array or DataArray, 1/s
    dims : tuple of str, optional
        Names of the leading dimensions (taken from ``L`` if it is a DataArray,
        else ``("triangle",)`` for 3-d input).

    Returns
    -------
    xarray.Dataset with
      ``D`` (..., i, j) 1/s, symmetric part;
      ``W`` (..., i, j) 1/s, skew part;
      ``spin`` W_yx, rad/s (counter-clockwise positive);
      ``volumetric_rate`` tr D, 1/s (areal rate in 2D; expansion positive);
      ``max_shear_rate`` d1 - d2, 1/s (engineering, >= 0);
      ``principal_angle`` direction of the major principal rate d1, rad;
      ``slip_angle`` direction of the maximum-shear line that slips, rad
      (see :func:`slip_angle`).
    """
    if isinstance(L, xr.DataArray) and dims is None:
        dims = tuple(L.dims[:-2])
    arr = _as_tensors(L, "L")
    if dims is None:
        dims = ("triangle",) if arr.ndim == 3 else tuple(f"dim_{k}" for k in range(arr.ndim - 2))
    if len(dims) != arr.ndim - 2:
        raise MeasureError(f"dims: {dims} does not match the {arr.ndim - 2} leading dimensions of L")
    Lt = np.swapaxes(arr, -1, -2)
    D = 0.5 * (arr + Lt)
    W = 0.5 * (arr - Lt)
    vol, gmax, theta, spin = rate_measures(D, W)
    return xr.Dataset({
        "D": tensor_da(D, dims, "1/s", "rate of deformation D = sym(L)"),
        "W": tensor_da(W, dims, "1/s", "spin tensor W = skew(L)"),
        "spin": da(spin, dims, "rad/s", "spin W_yx, counter-clockwise positive"),
        "volumetric_rate": da(vol, dims, "1/s", "volumetric (areal) rate tr D, expansion positive"),
        "max_shear_rate": da(gmax, dims, "1/s", "maximum engineering shear rate d1 - d2"),
        "principal_angle": da(theta, dims, "rad", "direction of the major principal rate"),
        "slip_angle": da(slip_angle(D, spin), dims, "rad", "direction of the slipping maximum-shear line"),
    })


def resolved_shear_rate(D, angle):
    """Engineering shear rate 2 t.D.n resolved on a band of direction ``angle``.

    ``t = (cos a, sin a)``, ``n = (-sin a, cos a)``. For simple shear along the
    band (``v = g (n.x) t``) this is g. ``D`` is (..., 2, 2), ``angle`` broadcasts
    against the leading dimensions. Returns a numpy array, 1/s.
    """
    D = _as_tensors(D, "D")
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    dxy = 0.5 * (D[..., 0, 1] + D[..., 1, 0])
    # 2 t.D.n = 2 [ (Dyy - Dxx) c s + Dxy (c^2 - s^2) ]
    return 2.0 * ((D[..., 1, 1] - D[..., 0, 0]) * c * s + dxy * (c * c - s * s))


def finite_difference_velocities(positions, times, scheme: str = "central") -> xr.DataArray:
    """Centroid velocities from positions stored at successive frames.

    Parameters
    ----------
    positions : (F, N, 2) array, m, F >= 2
    times : (F,) array, s, strictly increasing
    scheme : {"central", "forward", "backward"}
        ``central`` uses (x[k+1] - x[k-1]) / (t[k+1] - t[k-1]) inside and
        one-sided differences at the first and last frames; it is second-order
        accurate for equal spacing. ``forward`` (x[k+1]-x[k])/dt is the
        velocity of the interval starting at frame k (last frame: backward).

    Returns
    -------
    xarray.DataArray, dims (frame, particle, xy), m/s
    """
    x = np.asarray(positions, dtype=np.float64)
    if x.ndim != 3 or x.shape[2] != 2:
        raise MeasureError(f"positions: expected shape (F, N, 2), got {x.shape}")
    if x.shape[0] < 2:
        raise MeasureError(f"positions: at least 2 frames are needed, got {x.shape[0]}")
    if not np.all(np.isfinite(x)):
        raise MeasureError("positions: values must be finite (found NaN or inf)")
    t = as_vector(times, "times", x.shape[0])
    if np.any(np.diff(t) <= 0.0):
        raise MeasureError("times: must be strictly increasing")
    check_choice(scheme, "scheme", {"central", "forward", "backward"})
    dt = np.diff(t)[:, None, None]
    fwd = np.diff(x, axis=0) / dt
    v = np.empty_like(x)
    if scheme == "forward":
        v[:-1] = fwd
        v[-1] = fwd[-1]
    elif scheme == "backward":
        v[1:] = fwd
        v[0] = fwd[0]
    else:
        v[1:-1] = (x[2:] - x[:-2]) / (t[2:] - t[:-2])[:, None, None]
        v[0] = fwd[0]
        v[-1] = fwd[-1]
    return da(v, ("frame", "particle", "xy"), "m/s", f"centroid velocity ({scheme} difference)")


def _csr_neighbours(x, radius):
    """Neighbour lists within ``radius`` (each point included in its own list) as CSR."""
    n = x.shape[0]
    pairs = cKDTree(x).query_pairs(radius, output_type="ndarray")
    src = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(n)])
    dst = np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(n)])
    order = np.argsort(src, kind="stable")
    dst = np.ascontiguousarray(dst[order], dtype=np.int64)
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=offsets[1:])
    return offsets, dst


@numba.njit(**JIT)
def _lsq_gradient(x, v, offsets, nbr, out, count, cond):
    """Least-squares L over each neighbourhood: (sum dv dx^T)(sum dx dx^T)^-1, dx about the mean."""
    for p in range(offsets.shape[0] - 1):
        lo, hi = offsets[p], offsets[p + 1]
        m = hi - lo
        count[p] = m
        mx = 0.0
        my = 0.0
        mu = 0.0
        mv = 0.0
        for k in range(lo, hi):
            q = nbr[k]
            mx += x[q, 0]
            my += x[q, 1]
            mu += v[q, 0]
            mv += v[q, 1]
        mx /= m
        my /= m
        mu /= m
        mv /= m
        sxx = 0.0
        sxy = 0.0
        syy = 0.0
        ux = 0.0
        uy = 0.0
        vx = 0.0
        vy = 0.0
        for k in range(lo, hi):
            q = nbr[k]
            dx = x[q, 0] - mx
            dy = x[q, 1] - my
            du = v[q, 0] - mu
            dv = v[q, 1] - mv
            sxx += dx * dx
            sxy += dx * dy
            syy += dy * dy
            ux += du * dx
            uy += du * dy
            vx += dv * dx
            vy += dv * dy
        det = sxx * syy - sxy * sxy
        tr = sxx + syy
        disc = max(tr * tr - 4.0 * det, 0.0)
        lmin = 0.5 * (tr - np.sqrt(disc))
        lmax = 0.5 * (tr + np.sqrt(disc))
        cond[p] = lmax / lmin if lmin > 0.0 else np.inf
        if m < 3 or det <= 0.0:
            out[p, 0, 0] = np.nan
            out[p, 0, 1] = np.nan
            out[p, 1, 0] = np.nan
            out[p, 1, 1] = np.nan
            continue
        inv = 1.0 / det
        out[p, 0, 0] = (ux * syy - uy * sxy) * inv
        out[p, 0, 1] = (uy * sxx - ux * sxy) * inv
        out[p, 1, 0] = (vx * syy - vy * sxy) * inv
        out[p, 1, 1] = (vy * sxx - vx * sxy) * inv


def least_squares_gradient(positions, velocities, radius: float, min_neighbours: int = 4,
                           max_condition: float = 100.0) -> xr.Dataset:
    """Best-fit velocity gradient over the neighbourhood of every particle.

    For particle p, L minimises ``sum_q |(v_q - <v>) - L (x_q - <x>)|^2`` over the
    particles q whose centroids lie within ``radius`` of x_p (p included),
    ``<.>`` being neighbourhood means.

    Trade-off against reference triangles: a neighbourhood of n particles
    averages out the particle-scale fluctuation of the velocities (noise falls
    roughly as 1/sqrt(n)), but it also averages the *true* gradient over a disc
    of radius ``radius``: a band edge is smeared over about 2 * radius, so
    band widths read from this field are too large by up to that much, and
    rates in a band narrower than ~4 * radius are underestimated. Triangles
    resolve one particle spacing and are exact for any affine field, but carry
    the full particle-scale noise. Both are exact for affine fields.

    Parameters
    ----------
    positions : (N, 2) array, m
    velocities : (N, 2) array, m/s
    radius : float, m, > 0
    min_neighbours : int, >= 3
        Particles with fewer neighbours (themselves included) get NaN.
    max_condition : float, >= 1
        Neighbourhoods whose position scatter is this anisotropic (ratio of the
        principal second moments, e.g. a row of particles along a wall) get NaN.

    Returns
    -------
    xarray.Dataset with ``L`` (particle, i, j) 1/s, ``n_neighbours`` (particle)
    and ``condition`` (particle).
    """
    x = as_points(positions, "positions")
    v = as_points(velocities, "velocities", x.shape[0])
    check_scalar(radius, "radius", 0.0, low_inclusive=False)
    check_scalar(min_neighbours, "min_neighbours", 3, integer=True)
    check_scalar(max_condition, "max_condition", 1.0)
    offsets, nbr = _csr_neighbours(x, radius)
    n = x.shape[0]
    L = np.empty((n, 2, 2))
    count = np.empty(n, dtype=np.int64)
    cond = np.empty(n)
    _lsq_gradient(x, v, offsets, nbr, L, count, cond)
    bad = (count < min_neighbours) | (cond > max_condition)
    L[bad] = np.nan
    return xr.Dataset({
        "L": tensor_da(L, ("particle",), "1/s", "least-squares velocity gradient", radius=radius),
        "n_neighbours": da(count, ("particle",), "1", "particles in the neighbourhood"),
        "condition": da(cond, ("particle",), "1", "anisotropy of the neighbourhood scatter"),
    })


@numba.njit(**JIT)
def _triangles_to_particles(tri, weight, value, n, out):
    """Weighted mean over the triangles incident to each particle (NaN values skipped)."""
    acc = np.zeros(n)
    wsum = np.zeros(n)
    for t in range(tri.shape[0]):
        if not np.isfinite(value[t]):
            continue
        w = weight[t]
        for k in range(3):
            p = tri[t, k]
            acc[p] += w * value[t]
            wsum[p] += w
    for p in range(n):
        out[p] = acc[p] / wsum[p] if wsum[p] > 0.0 else np.nan


def triangles_to_particles(triangles, values, weights, n_particles: int) -> np.ndarray:
    """Map a per-triangle scalar to particles: weighted mean over incident triangles.

    Parameters
    ----------
    triangles : (T, 3) int array
    values : (T,) array (NaN entries are skipped)
    weights : (T,) array, >= 0 (e.g. triangle areas)
    n_particles : int

    Returns
    -------
    (n_particles,) float64 array, NaN for particles in no triangle.
    """
    n = check_scalar(n_particles, "n_particles", 1, integer=True)
    tri = as_index(triangles, "triangles", n, (3,))
    val = as_vector(values, "values", tri.shape[0], allow_nan=True)
    w = as_vector(weights, "weights", tri.shape[0])
    if np.any(w < 0):
        raise MeasureError("weights: must be >= 0")
    out = np.empty(n)
    _triangles_to_particles(tri, w, val, n, out)
    return out


def shear_strain_field(reference_positions, positions, triangles=None) -> xr.Dataset:
    """Total shear strain and areal strain between a reference and a current frame.

    Per triangle of the reference configuration the deformation gradient F is
    computed; the shear strain is ``lambda1 - lambda2``, the difference of the
    principal stretches (singular values of F), which equals the engineering
    shear gamma exactly for simple shear ``F = I + gamma t (x) n`` at any
    magnitude and tends to the small-strain ``eps1 - eps2``. The areal strain
    is ``det F - 1``. Particle values are area-weighted (reference area) means
    over the incident triangles.

    Parameters
    ----------
    reference_positions : (N, 2) array, m
    positions : (N, 2) array, m
    triangles : (T, 3) int array, optional
        Default: Delaunay triangles of the reference positions (min angle 15 deg).

    Returns
    -------
    xarray.Dataset with ``shear_strain`` and ``areal_strain`` on both
    ``particle`` and ``triangle`` dims (``*_triangle`` names for the latter).
    """
    from .triangles import delaunay_triangles

    X = as_points(reference_positions, "reference_positions")
    x = as_points(positions, "positions", X.shape[0])
    if triangles is None:
        triangles = delaunay_triangles(X).triangles
    tri = as_index(triangles, "triangles", X.shape[0], (3,))
    F = _gradient_array(X, x, tri)
    det = F[:, 0, 0] * F[:, 1, 1] - F[:, 0, 1] * F[:, 1, 0]
    # singular values of a 2x2 matrix are Q + R and |Q - R| with Q, R below, so
    # lambda1 - lambda2 = 2 min(Q, R) without the cancellation of sqrt(|F|^2 - 2 det)
    Q = np.hypot(0.5 * (F[:, 0, 0] + F[:, 1, 1]), 0.5 * (F[:, 1, 0] - F[:, 0, 1]))
    R = np.hypot(0.5 * (F[:, 0, 0] - F[:, 1, 1]), 0.5 * (F[:, 1, 0] + F[:, 0, 1]))
    gamma = 2.0 * np.minimum(Q, R)
    e1 = X[tri[:, 1]] - X[tri[:, 0]]
    e2 = X[tri[:, 2]] - X[tri[:, 0]]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    n = X.shape[0]
    g_p = np.empty(n)
    a_p = np.empty(n)
    _triangles_to_particles(tri, area, gamma, n, g_p)
    _triangles_to_particles(tri, area, det - 1.0, n, a_p)
    return xr.Dataset({
        "shear_strain": da(g_p, ("particle",), "1", "total shear strain lambda1 - lambda2"),
        "areal_strain": da(a_p, ("particle",), "1", "areal strain det F - 1"),
        "shear_strain_triangle": da(gamma, ("triangle",), "1", "total shear strain lambda1 - lambda2"),
        "areal_strain_triangle": da(det - 1.0, ("triangle",), "1", "areal strain det F - 1"),
    })
