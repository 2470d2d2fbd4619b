"""Shear-band identification: the paper's three views as data, and automatic detection.

Views (Figure 1 of the paper), each returned as an xarray object to plot later:

* :func:`painted_grid` -- a grid painted on the undeformed specimen and carried
  by the particle displacement field;
* :func:`particle_rotation` -- rotation of each particle since the initial state;
* :func:`max_shear_segments` -- per reference triangle, a segment along the
  slipping maximum-shear direction whose length is the shear rate.

Detection (:class:`BandDetector`), documented in docs/local-measures.md:

1. threshold a per-particle field (accumulated shear strain or |rotation|)
   by Otsu's method (or a given value);
2. Hough transform of the above-threshold particles: the strongest line is a
   band; its particles are removed and the next line is sought, up to
   ``max_bands`` while the peak keeps ``secondary_fraction`` of the first's votes
   (this finds both arms of an X);
3. each line is refined by a total-least-squares fit to the above-threshold
   particles within the band (ignoring those near the other bands), and the
   width is the full width at half maximum of the field's profile across the
   band (background = median far from the band).
"""

from __future__ import annotations

import numba
import numpy as np
import xarray as xr
from scipy.spatial import Delaunay, cKDTree

from dembench._numba import JIT
from ._common import MeasureError, as_points, as_vector, check_scalar, da
from ._common import as_index
from .kinematics import rate_measures, slip_angle


# --------------------------------------------------------------------------- views

class PaintedGrid:
    """A grid painted on the reference configuration, to be carried to any later one.

    Every grid-line sample X is located once in the Delaunay triangulation of
    the reference centroids; :meth:`at` moves it by the barycentric
    interpolation of its triangle's three particle displacements (the
    displacement field that is affine on each reference triangle). Samples
    outside the triangulation are NaN.

    Parameters
    ----------
    reference_positions : (N, 2) array, m
    spacing : float, m, > 0
        Distance between grid lines.
    bounds : (xmin, ymin, xmax, ymax), m, optional
        Painted region; default the bounding box of the reference centroids.
    samples_per_cell : int, >= 1
        Samples per grid cell along each line, so deformed lines can bend.
    """

    def __init__(self, reference_positions, spacing: float, bounds=None, samples_per_cell: int = 4):
        X = as_points(reference_positions, "reference_positions")
        check_scalar(spacing, "spacing", 0.0, low_inclusive=False)
        check_scalar(samples_per_cell, "samples_per_cell", 1, 1000, integer=True)
        if bounds is None:
            x0, y0 = X.min(axis=0)
            x1, y1 = X.max(axis=0)
        else:
            b = np.asarray(bounds, dtype=np.float64)
            if b.shape != (4,) or not np.all(np.isfinite(b)) or b[2] <= b[0] or b[3] <= b[1]:
                raise MeasureError(f"bounds: expected finite (xmin, ymin, xmax, ymax) with max > min, got {bounds}")
            x0, y0, x1, y1 = b
        nx = int(np.floor((x1 - x0) / spacing)) + 1
        ny = int(np.floor((y1 - y0) / spacing)) + 1
        if nx * ny > 10_000_000:
            raise MeasureError(f"spacing: {spacing} gives {nx}x{ny} grid lines; choose a larger spacing")
        gx = x0 + spacing * np.arange(nx)
        gy = y0 + spacing * np.arange(ny)
        m = int(samples_per_cell)
        sx = np.linspace(x0, x0 + spacing * (nx - 1), m * (nx - 1) + 1)
        sy = np.linspace(y0, y0 + spacing * (ny - 1), m * (ny - 1) + 1)
        self.spacing = spacing
        self.h_reference = np.stack(np.broadcast_arrays(sx[None, :], gy[:, None]), axis=-1)
        self.v_reference = np.stack(np.broadcast_arrays(gx[:, None], sy[None, :]), axis=-1)
        self.reference = X
        tri = np.ascontiguousarray(Delaunay(X).simplices, dtype=np.int64)
        self._h = self._locate(self.h_reference, X, tri)
        self._v = self._locate(self.v_reference, X, tri)

    @staticmethod
    def _locate(ref, X, tri):
        """Corner particles (S, 3) and barycentric weights (S, 3) of each sample; -1 outside."""
        cen = (X[tri[:, 0]] + X[tri[:, 1]] + X[tri[:, 2]]) / 3.0
        tree = cKDTree(cen)
        pts = np.ascontiguousarray(ref.reshape(-1, 2))
        corners = np.full((pts.shape[0], 3), -1, dtype=np.int64)
        weights = np.zeros((pts.shape[0], 3))
        # scipy's find_simplex walk is pathologically slow on lattice-like
        # point sets, so candidates come from the nearest triangle centroids
        todo = np.arange(pts.shape[0])
        for k in (8, 32, 128):
            if todo.size == 0:
                break
            _, cand = tree.query(pts[todo], k=min(k, tri.shape[0]))
            cand = np.ascontiguousarray(np.atleast_2d(cand).reshape(todo.size, -1), dtype=np.int64)
            found = np.full(todo.size, -1, dtype=np.int64)
            bary = np.zeros((todo.size, 3))
            _locate(pts[todo], X, tri, cand, found, bary)
            ok = found >= 0
            corners[todo[ok]] = tri[found[ok]]
            weights[todo[ok]] = bary[ok]
            todo = todo[~ok]
        return pts, corners, weights

    def _carry(self, located, positions, shape):
        pts, corners, weights = located
        out = np.full_like(pts, np.nan)
        ok = corners[:, 0] >= 0
        disp = positions - self.reference
        out[ok] = pts[ok] + np.einsum("kc,kcx->kx", weights[ok], disp[corners[ok]])
        return out.reshape(shape)

    def lines(self, positions):
        """Deformed (horizontal, vertical) grid lines at ``positions``: (hline, hsample, 2) and
        (vline, vsample, 2) arrays, m."""
        x = as_points(positions, "positions", self.reference.shape[0])
        return (self._carry(self._h, x, self.h_reference.shape),
                self._carry(self._v, x, self.v_reference.shape))


def painted_grid(reference_positions, positions, spacing: float, bounds=None,
                 samples_per_cell: int = 4) -> xr.Dataset:
    """A grid painted on the reference configuration, deformed with the particles.

    See :class:`PaintedGrid` (which locates the samples once for many frames).

    Parameters
    ----------
    reference_positions : (N, 2) array, m
    positions : (N, 2) array, m
    spacing : float, m, > 0
    bounds : (xmin, ymin, xmax, ymax), m, optional
    samples_per_cell : int, >= 1

    Returns
    -------
    xarray.Dataset with ``h_reference``/``h_position`` (hline, hsample, xy) and
    ``v_reference``/``v_position`` (vline, vsample, xy), m.
    """
    g = PaintedGrid(reference_positions, spacing, bounds, samples_per_cell)
    h, v = g.lines(positions)
    return xr.Dataset({
        "h_reference": da(g.h_reference, ("hline", "hsample", "xy"), "m", "horizontal grid lines, reference"),
        "h_position": da(h, ("hline", "hsample", "xy"), "m", "horizontal grid lines, deformed"),
        "v_reference": da(g.v_reference, ("vline", "vsample", "xy"), "m", "vertical grid lines, reference"),
        "v_position": da(v, ("vline", "vsample", "xy"), "m", "vertical grid lines, deformed"),
    }, attrs={"spacing": spacing})


@numba.njit(**JIT)
def _locate(p, x, tri, cand, found, bary):
    """First candidate triangle containing each point, with the point's barycentric coordinates."""
    for i in range(p.shape[0]):
        for m in range(cand.shape[1]):
            t = cand[i, m]
            a, b, c = tri[t, 0], tri[t, 1], tri[t, 2]
            e1x = x[b, 0] - x[a, 0]
            e1y = x[b, 1] - x[a, 1]
            e2x = x[c, 0] - x[a, 0]
            e2y = x[c, 1] - x[a, 1]
            det = e1x * e2y - e2x * e1y
            if det == 0.0:
                continue
            rx = p[i, 0] - x[a, 0]
            ry = p[i, 1] - x[a, 1]
            l1 = (rx * e2y - e2x * ry) / det
            l2 = (e1x * ry - rx * e1y) / det
            tol = -1e-12
            if l1 >= tol and l2 >= tol and 1.0 - l1 - l2 >= tol:
                found[i] = t
                bary[i, 0] = 1.0 - l1 - l2
                bary[i, 1] = l1
                bary[i, 2] = l2
                break


def particle_rotation(angles, reference_angles) -> xr.DataArray:
    """Rotation of each particle since the reference frame, rad (counter-clockwise positive).

    ``angles`` must be unwrapped (continuous in time) for rotations beyond
    +-pi; for a trajectory use :func:`rotation_history`.

    Parameters
    ----------
    angles, reference_angles : (N,) arrays, rad
    """
    a = as_vector(angles, "angles")
    a0 = as_vector(reference_angles, "reference_angles", a.shape[0])
    return da(a - a0, ("particle",), "rad", "particle rotation since the reference frame")


def rotation_history(angles) -> xr.DataArray:
    """Rotation since frame 0 for a trajectory of angles (F, N), unwrapped along frames.

    Unwrapping assumes that no particle turns by more than pi between two
    stored frames; it is harmless when the angles are already continuous.
    """
    a = np.asarray(angles, dtype=np.float64)
    if a.ndim != 2:
        raise MeasureError(f"angles: expected shape (F, N), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise MeasureError("angles: values must be finite (found NaN or inf)")
    u = np.unwrap(a, axis=0)
    return da(u - u[0], ("frame", "particle"), "rad", "particle rotation since frame 0")


def max_shear_segments(positions, L, triangles, scale: float | None = None) -> xr.Dataset:
    """Maximum-shear-rate field as segments (the paper's Figure 1c).

    Parameters
    ----------
    positions : (N, 2) array, m
    L : (T, 2, 2) array or DataArray, 1/s -- from :func:`velocity_gradient`
    triangles : (T, 3) int array
    scale : float, s * m (length per unit rate), optional
        Segment length = scale * max_shear_rate. Default: the 99th percentile
        rate maps to the median triangle edge.

    Returns
    -------
    xarray.Dataset (triangle) with ``center``, ``start``, ``end`` (triangle, xy) m,
    ``angle`` rad (direction of the slipping maximum-shear line, see
    :func:`dembench.measure.kinematics.slip_angle`), ``magnitude`` 1/s.
    """
    x = as_points(positions, "positions")
    tri = as_index(triangles, "triangles", x.shape[0], (3,))
    arr = np.asarray(L.values if isinstance(L, xr.DataArray) else L, dtype=np.float64)
    if arr.shape != (tri.shape[0], 2, 2):
        raise MeasureError(f"L: expected shape ({tri.shape[0]}, 2, 2), got {arr.shape}")
    D = 0.5 * (arr + np.swapaxes(arr, 1, 2))
    spin = 0.5 * (arr[:, 1, 0] - arr[:, 0, 1])
    _, gmax, _, _ = rate_measures(D)
    ang = slip_angle(D, spin)
    cen = (x[tri[:, 0]] + x[tri[:, 1]] + x[tri[:, 2]]) / 3.0
    if scale is None:
        edge = np.hypot(*(x[tri[:, 1]] - x[tri[:, 0]]).T)
        ref = np.nanpercentile(gmax, 99) if np.any(np.isfinite(gmax)) else 0.0
        scale = float(np.median(edge) / ref) if ref > 0 else 0.0
    else:
        check_scalar(scale, "scale", 0.0)
    half = 0.5 * scale * gmax[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    return xr.Dataset({
        "center": da(cen, ("triangle", "xy"), "m", "triangle centroid"),
        "start": da(cen - half, ("triangle", "xy"), "m", "segment start"),
        "end": da(cen + half, ("triangle", "xy"), "m", "segment end"),
        "angle": da(ang, ("triangle",), "rad", "direction of the slipping maximum-shear line"),
        "magnitude": da(gmax, ("triangle",), "1/s", "maximum engineering shear rate"),
    }, attrs={"scale": scale})


# --------------------------------------------------------------------------- theory

def inclination_estimates(friction_angle: float, dilatancy_angle: float) -> xr.Dataset:
    """Classical shear-band inclinations to the minor principal stress direction, degrees.

    Mohr-Coulomb 45 + phi/2, Roscoe 45 + psi/2, Arthur et al. 45 + (phi + psi)/4.

    Parameters
    ----------
    friction_angle : float, degree, in [0, 90)
    dilatancy_angle : float, degree, in (-90, 90)
    """
    phi = check_scalar(friction_angle, "friction_angle", 0.0, 90.0, high_inclusive=False)
    psi = check_scalar(dilatancy_angle, "dilatancy_angle", -90.0, 90.0, False, False)
    return xr.Dataset({
        "mohr_coulomb": da(45.0 + phi / 2.0, (), "degree", "Mohr-Coulomb inclination 45 + phi/2"),
        "roscoe": da(45.0 + psi / 2.0, (), "degree", "Roscoe inclination 45 + psi/2"),
        "arthur": da(45.0 + (phi + psi) / 4.0, (), "degree", "Arthur inclination 45 + (phi + psi)/4"),
    }, attrs={"friction_angle": phi, "dilatancy_angle": psi})


# --------------------------------------------------------------------------- detection

def otsu_threshold(values, bins: int = 256) -> float:
    """Otsu's threshold: the cut maximising the between-class variance of a histogram.

    Parameters
    ----------
    values : (N,) array (NaN ignored)
    bins : int, >= 2
    """
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        raise MeasureError("values: no finite values to threshold")
    check_scalar(bins, "bins", 2, integer=True)
    lo, hi = float(v.min()), float(v.max())
    if hi <= lo:
        return lo
    hist, edges = np.histogram(v, bins=int(bins), range=(lo, hi))
    mids = 0.5 * (edges[1:] + edges[:-1])
    w0 = np.cumsum(hist)
    w1 = v.size - w0
    s0 = np.cumsum(hist * mids)
    m0 = s0 / np.maximum(w0, 1)
    m1 = (s0[-1] - s0) / np.maximum(w1, 1)
    between = w0 * w1 * (m0 - m1) ** 2
    k = int(np.argmax(between[:-1]))
    return float(edges[k + 1])


@numba.njit(**JIT)
def _hough(p, weight, cos_t, sin_t, rho0, bin_width, n_bins, acc):
    for i in range(p.shape[0]):
        w = weight[i]
        if w == 0.0:
            continue
        for k in range(cos_t.shape[0]):
            r = p[i, 0] * cos_t[k] + p[i, 1] * sin_t[k]
            b = int(np.floor((r - rho0) / bin_width))
            if 0 <= b < n_bins:
                acc[k, b] += w


def _tls_line(p):
    """Centroid and unit direction of the total-least-squares line through points p."""
    c = p.mean(axis=0)
    q = p - c
    _, vec = np.linalg.eigh(q.T @ q)
    t = vec[:, 1]
    if t[0] < 0 or (t[0] == 0 and t[1] < 0):
        t = -t
    return c, t


def _centreline_fit(p, c, t, bin_length):
    """Refit a band line from the mean offset of its points in bins along the band.

    A total-least-squares line through the band's points is biased when the
    band is cut obliquely by the specimen edges (the point cloud is then a
    parallelogram, whose principal axis leans towards the cut); the mean
    offset in bins that span the full band width is not. Bins holding fewer
    than 90% of the median count (the cut ends), and the outermost
    remaining ones, are left out.
    """
    nrm = np.array([-t[1], t[0]])
    u = (p - c) @ t
    s = (p - c) @ nrm
    nb = max(int(np.ceil(np.ptp(u) / bin_length)), 1)
    idx = np.minimum(((u - u.min()) / bin_length).astype(np.int64), nb - 1)
    cnt = np.bincount(idx, minlength=nb).astype(np.float64)
    if np.count_nonzero(cnt) < 3:
        return _tls_line(p)
    su = np.bincount(idx, weights=u, minlength=nb)
    ss = np.bincount(idx, weights=s, minlength=nb)
    full = cnt >= 0.9 * np.median(cnt[cnt > 0])
    # the outermost full bins may still be clipped at a corner of the cut
    ends = np.flatnonzero(full)
    if ends.size >= 5:
        full[ends[0]] = full[ends[-1]] = False
    if full.sum() < 3:
        return _tls_line(p)
    w = cnt[full]
    um, sm = su[full] / w, ss[full] / w
    A = np.column_stack([np.ones_like(um), um]) * np.sqrt(w)[:, None]
    a, b = np.linalg.lstsq(A, sm * np.sqrt(w), rcond=None)[0]
    t_new = t + b * nrm
    t_new /= np.hypot(*t_new)
    if t_new[0] < 0 or (t_new[0] == 0 and t_new[1] < 0):
        t_new = -t_new
    return c + a * nrm, t_new


def _fwhm(s, values, bin_width, half_window):
    """Full width at half maximum of the binned profile values(s) about s = 0, and its background."""
    nb = int(np.ceil(half_window / bin_width))
    edges = bin_width * (np.arange(-nb, nb + 1) - 0.5)
    idx = np.digitize(s, edges) - 1
    ok = (idx >= 0) & (idx < edges.size - 1)
    sums = np.bincount(idx[ok], weights=values[ok], minlength=edges.size - 1)
    cnt = np.bincount(idx[ok], minlength=edges.size - 1)
    prof = np.where(cnt > 0, sums / np.maximum(cnt, 1), np.nan)
    centres = 0.5 * (edges[1:] + edges[:-1])
    outer = np.abs(centres) > 0.6 * half_window
    bg_vals = prof[outer & np.isfinite(prof)]
    background = float(np.median(bg_vals)) if bg_vals.size else 0.0
    # peak from a 3-bin running mean, so one noisy bin does not set the level
    finite = np.isfinite(prof)
    pf = np.where(finite, prof, 0.0)
    sm = np.convolve(pf, np.ones(3), "same") / np.maximum(np.convolve(finite * 1.0, np.ones(3), "same"), 1)
    search = np.abs(centres) <= 0.5 * half_window
    k0 = int(np.argmax(np.where(search, sm, -np.inf)))
    peak = float(sm[k0])
    if not peak > background:
        return np.nan, background, peak
    half = background + 0.5 * (peak - background)

    def crossing(direction):
        k = k0
        while 0 <= k + direction < sm.size:
            nxt = k + direction
            if sm[nxt] < half:
                frac = (sm[k] - half) / (sm[k] - sm[nxt])
                return centres[k] + direction * frac * bin_width
            k = nxt
        return np.nan

    return crossing(+1) - crossing(-1), background, peak


class BandDetector:
    """Find shear bands (centreline, inclination, width) in a per-particle field.

    Parameters
    ----------
    max_bands : int, 1..8
        Bands sought; 2 finds the X-shaped pair.
    threshold : float or "otsu"
        Field value above which a particle is a band candidate.
    angle_step : float, degree, in (0, 5]
        Hough angular resolution (the TLS refinement is not limited by it).
    bin_width : float, m, optional
        Hough distance bin and profile bin; default 1.5 x the median
        nearest-neighbour distance (about one particle diameter).
    secondary_fraction : float in (0, 1]
        A further band is accepted when its Hough peak has at least this
        fraction of the first band's votes.
    min_separation : float, degree
        Minimum angle between two accepted bands.
    sigma3_direction : float, degree
        Direction of the minor principal stress (x axis for a biaxial test
        with vertical loading); inclinations are measured from it.
    friction_angle, dilatancy_angle : float, degree, optional
        When both are given the result carries the Mohr-Coulomb, Roscoe and
        Arthur inclinations beside the measured one.
    """

    def __init__(self, max_bands: int = 2, threshold="otsu", angle_step: float = 0.25,
                 bin_width: float | None = None, secondary_fraction: float = 0.35,
                 min_separation: float = 20.0, sigma3_direction: float = 0.0,
                 friction_angle: float | None = None, dilatancy_angle: float | None = None,
                 refine_iterations: int = 3):
        self.max_bands = check_scalar(max_bands, "max_bands", 1, 8, integer=True)
        if isinstance(threshold, str):
            if threshold != "otsu":
                raise MeasureError(f"threshold: {threshold!r} is neither a number nor 'otsu'")
        else:
            check_scalar(threshold, "threshold")
        self.threshold = threshold
        self.angle_step = check_scalar(angle_step, "angle_step", 0.0, 5.0, low_inclusive=False)
        self.bin_width = None if bin_width is None else check_scalar(
            bin_width, "bin_width", 0.0, low_inclusive=False)
        self.secondary_fraction = check_scalar(secondary_fraction, "secondary_fraction", 0.0, 1.0,
                                               low_inclusive=False)
        self.min_separation = check_scalar(min_separation, "min_separation", 0.0, 90.0)
        self.sigma3_direction = check_scalar(sigma3_direction, "sigma3_direction")
        self.refine_iterations = check_scalar(refine_iterations, "refine_iterations", 0, 20, integer=True)
        self.theory = None
        if (friction_angle is None) != (dilatancy_angle is None):
            raise MeasureError("friction_angle, dilatancy_angle: give both or neither")
        if friction_angle is not None:
            self.theory = inclination_estimates(friction_angle, dilatancy_angle)

    def compute(self, points, values) -> xr.Dataset:
        """Detect bands.

        Parameters
        ----------
        points : (N, 2) array, m -- particle centroids (current or reference frame)
        values : (N,) array -- e.g. ``shear_strain_field(...).shear_strain`` or
            ``abs(particle_rotation(...))``; NaN entries are ignored.

        Returns
        -------
        xarray.Dataset over dim ``band`` (strongest first): ``centre``, ``start``,
        ``end`` (band, xy) m; ``direction`` degree in [0, 180) (of the centreline,
        from the x axis); ``inclination`` degree in [0, 90] (acute angle to the
        sigma3 direction); ``width`` m (FWHM of the field across the band);
        ``length`` m; ``n_particles``; ``votes``; plus ``mohr_coulomb``,
        ``roscoe``, ``arthur`` when the angles were given. Attribute
        ``threshold``. An empty ``band`` dim means nothing was found.
        """
        return self._dataset(self.detect(points, values))

    def detect(self, points, values, seeds=None) -> dict:
        """``compute``'s result as a dict of numpy arrays (the Dataset's variables).

        ``seeds``: a previous result (dict with ``centre``, ``direction``,
        ``width``, one row per band) whose lines replace the Hough search as the
        provisional lines; the refinement then follows each band from there
        (tracking a band from frame to frame, as ``RunAnalysis`` does).
        """
        p = as_points(points, "points")
        v = as_vector(values, "values", p.shape[0], allow_nan=True)
        if p.shape[0] < 10:
            raise MeasureError(f"points: at least 10 particles are needed, got {p.shape[0]}")
        return self._detect(p, v, seeds)

    def _detect(self, p, v, seeds=None) -> dict:
        """The detection on validated arrays: a dict of numpy arrays (the Dataset's variables).

        ``seeds``: a previous result (dict with ``centre``, ``direction``,
        ``width``) whose lines replace the Hough search as the provisional
        lines; the refinement then follows each band from there (tracking).
        """
        finite = np.isfinite(v)
        thr = otsu_threshold(v[finite]) if self.threshold == "otsu" else float(self.threshold)
        sel = finite & (v > thr)
        bw = self.bin_width
        if bw is None:
            d, _ = cKDTree(p).query(p, k=2)
            bw = 1.5 * float(np.median(d[:, 1]))
        centre = p.mean(axis=0)
        q = p - centre
        extent = float(np.max(np.hypot(q[:, 0], q[:, 1])))
        half_window = 0.25 * 2.0 * extent

        n_ang = int(round(180.0 / self.angle_step))
        theta = np.pi * np.arange(n_ang) / n_ang
        cos_t, sin_t = np.cos(theta), np.sin(theta)
        n_bins = int(np.ceil(2.0 * extent / bw)) + 2
        rho0 = -extent - bw

        remaining = sel.astype(np.float64)
        lines = []
        first_votes = None
        if seeds is not None:
            for c, dirn, w in zip(seeds["centre"], seeds["direction"], seeds["width"]):
                ang = np.radians(dirn) + np.pi / 2    # Hough normal angle of the line
                nrm = np.array([np.cos(ang), np.sin(ang)])
                lines.append((ang, float((np.asarray(c) - centre) @ nrm), float(w), np.nan))
        for _ in range(self.max_bands if seeds is None else 0):
            if remaining.sum() < 3:
                break
            acc = np.zeros((n_ang, n_bins))
            _hough(q, remaining, cos_t, sin_t, rho0, bw, n_bins, acc)
            # 3-bin sum in rho so a band straddling two bins is not split
            acc = acc + np.roll(acc, 1, axis=1) + np.roll(acc, -1, axis=1)
            for ang_prev, *_ in lines:
                dang = np.abs(((theta - ang_prev) + np.pi / 2) % np.pi - np.pi / 2)
                acc[dang < np.radians(self.min_separation)] = 0.0
            k, b = np.unravel_index(int(np.argmax(acc)), acc.shape)
            votes = float(acc[k, b])
            if first_votes is None:
                first_votes = votes
            elif votes < self.secondary_fraction * first_votes or votes <= 0:
                break
            rho = rho0 + (b + 0.5) * bw
            prof = acc[k]
            above = prof >= 0.5 * prof[b]
            lo = b
            while lo > 0 and above[lo - 1]:
                lo -= 1
            hi = b
            while hi < n_bins - 1 and above[hi + 1]:
                hi += 1
            w0 = max((hi - lo + 1) * bw - 2 * bw, bw)
            lines.append((theta[k], rho, w0, votes))
            s = q @ np.array([cos_t[k], sin_t[k]]) - rho
            remaining[np.abs(s) <= 0.5 * w0 + bw] = 0.0

        # refine: lines as (centre point c, direction t, width w)
        bands = []
        for ang, rho, w0, votes in lines:
            nrm = np.array([np.cos(ang), np.sin(ang)])
            bands.append({"c": rho * nrm, "t": np.array([-nrm[1], nrm[0]]), "w": w0, "votes": votes})

        def dist_to(bd, pts):
            nrm = np.array([-bd["t"][1], bd["t"][0]])
            return (pts - bd["c"]) @ nrm

        for it in range(self.refine_iterations + 1):
            for kb, bd in enumerate(bands):
                others = np.ones(p.shape[0], dtype=bool)
                for jb, other in enumerate(bands):
                    if jb != kb:
                        others &= np.abs(dist_to(other, q)) > 0.5 * other["w"] + bw
                s = dist_to(bd, q)
                core = sel & others & (np.abs(s) <= max(bd["w"], 2.0 * bw))
                if core.sum() >= 3:
                    if (kb == 0 and it == 0 and seeds is None) or core.sum() < 20:
                        bd["c"], bd["t"] = _tls_line(q[core])
                    else:
                        bd["c"], bd["t"] = _centreline_fit(q[core], bd["c"], bd["t"], max(bd["w"], 2.0 * bw))
                    s = dist_to(bd, q)
                use = others & finite & (np.abs(s) <= half_window)
                w, bg, pk = _fwhm(s[use], v[use], bw / 2.0, half_window)
                if np.isfinite(w) and w > 0:
                    bd["w"] = w
                bd["background"], bd["peak"] = bg, pk

        nb = len(bands)
        out_c = np.zeros((nb, 2))
        out_a = np.zeros((nb, 2))
        out_b = np.zeros((nb, 2))
        direction = np.zeros(nb)
        incl = np.zeros(nb)
        width = np.zeros(nb)
        npart = np.zeros(nb, dtype=np.int64)
        votes = np.zeros(nb)
        peak = np.zeros(nb)
        background = np.zeros(nb)
        for kb, bd in enumerate(bands):
            t = bd["t"]
            s = dist_to(bd, q)
            inband = sel & (np.abs(s) <= 0.5 * bd["w"])
            u = (q - bd["c"]) @ t
            if inband.sum() >= 2:
                u0, u1 = np.percentile(u[inband], [1.0, 99.0])
            else:
                u0, u1 = -0.5 * bw, 0.5 * bw
            a = centre + bd["c"] + u0 * t
            b = centre + bd["c"] + u1 * t
            out_a[kb], out_b[kb] = a, b
            out_c[kb] = 0.5 * (a + b)
            dirn = np.degrees(np.arctan2(t[1], t[0])) % 180.0
            direction[kb] = dirn
            rel = (dirn - self.sigma3_direction) % 180.0
            incl[kb] = min(rel, 180.0 - rel)
            width[kb] = bd["w"]
            npart[kb] = int(inband.sum())
            votes[kb] = bd["votes"]
            peak[kb], background[kb] = bd.get("peak", np.nan), bd.get("background", np.nan)
        length = np.hypot(*(out_b - out_a).T) if nb else np.zeros(0)
        return dict(centre=out_c, start=out_a, end=out_b, direction=direction, inclination=incl,
                    width=width, length=length, n_particles=npart, votes=votes, peak=peak,
                    background=background, threshold=thr, bin_width=bw)

    def _dataset(self, r: dict) -> xr.Dataset:
        ds = xr.Dataset({
            "centre": da(r["centre"], ("band", "xy"), "m", "midpoint of the band centreline"),
            "start": da(r["start"], ("band", "xy"), "m", "start of the band centreline"),
            "end": da(r["end"], ("band", "xy"), "m", "end of the band centreline"),
            "direction": da(r["direction"], ("band",), "degree", "centreline direction from the x axis"),
            "inclination": da(r["inclination"], ("band",), "degree",
                              "acute angle between band and sigma3 direction"),
            "width": da(r["width"], ("band",), "m", "band width (FWHM of the field across the band)"),
            "length": da(r["length"], ("band",), "m", "length of the centreline"),
            "n_particles": da(r["n_particles"], ("band",), "1", "above-threshold particles within the band"),
            "votes": da(r["votes"], ("band",), "1", "Hough votes of the band"),
            "peak": da(r["peak"], ("band",), "1", "peak of the field's profile across the band (3-bin mean)"),
            "background": da(r["background"], ("band",), "1",
                             "background of the profile (median of its outer part)"),
        }, coords={"band": np.arange(r["direction"].shape[0])},
            attrs={"threshold": r["threshold"], "bin_width": r["bin_width"],
                   "sigma3_direction": self.sigma3_direction})
        if self.theory is not None:
            for k in ("mohr_coulomb", "roscoe", "arthur"):
                ds[k] = self.theory[k]
            ds.attrs.update(self.theory.attrs)
        return ds
