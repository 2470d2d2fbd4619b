"""Statistics of correlated series and of replicated experiments (issue 14's validation).

Plain numpy / scipy / statsmodels / pymbar, no dataset layout: the functions take
arrays, so a notebook can call them alone. :mod:`dembench.measure.experiment_validation`
applies them to a combined experiment dataset.

steady_state            start of the steady state (pymbar's equilibration detection,
                        MSER-5 as a cross-check), its mean and the mean's uncertainty with
                        the autocorrelation (pymbar's statistical inefficiency)
mser                    MSER truncation point (White 1997), batch size m
statistical_inefficiency  g = 1 + 2 sum_t (1 - t/N) C(t), pymbar's estimator
block_sem               the mean's standard error by block averaging (a cross-check of g)
tost                    equivalence of two groups by two one-sided t-tests (statsmodels)
tost_z                  the same from two estimates and their standard errors (normal)
factor_anova            F-test of a factor across groups, one-way or in blocks (replicates)
split_strain            where replicated curves of several groups split, by a persistent F-test
trend                   least-squares slope of per-run values on a regressor, with its p-value
friction_angle, dilatancy_angle, dilation_rate   the angles the band theories need

Sign conventions are the project's: axial and volumetric strain compression positive
(dilation negative), angles in degrees.
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats as _st

from ._common import MeasureError, as_vector

__all__ = ["SteadyState", "steady_state", "mser", "statistical_inefficiency", "block_sem", "tost",
           "tost_z", "factor_anova", "split_strain", "trend", "friction_angle", "dilatancy_angle",
           "dilation_rate"]


def _timeseries():
    """pymbar.timeseries, imported without the two warnings pymbar logs on import.

    pymbar's MBAR solvers can use jax; its timeseries module (all this project uses)
    is numpy only, so the "JAX not found" warning says nothing about what we run.
    The timeseries module's caution (g underestimates the correlation when the
    series is not long against it) is stated in the validation report instead.
    """
    logs = [logging.getLogger(n) for n in ("pymbar.mbar_solvers", "pymbar.timeseries")]
    levels = [log.level for log in logs]
    for log in logs:
        log.setLevel(logging.ERROR)
    try:
        from pymbar import timeseries
    finally:
        for log, level in zip(logs, levels):
            log.setLevel(level)
    return timeseries


def _series(x, name: str, min_len: int = 2) -> np.ndarray:
    a = as_vector(x, name)
    if a.size < min_len:
        raise MeasureError(f"{name}: expected at least {min_len} values, got {a.size}")
    return a


# --------------------------------------------------------------------------- one series

def statistical_inefficiency(x, mintime: int = 3) -> float:
    """Statistical inefficiency g of a series (pymbar.timeseries.statistical_inefficiency).

    g = 1 + 2 sum_{t=1}^{N-1} (1 - t/N) C(t), C the normalised autocorrelation,
    summed until C first drops to zero (after ``mintime`` lags); g >= 1. The
    variance of the mean of N correlated values is var(x) g / N.

    Parameters
    ----------
    x : (N,) array, N >= 2
    mintime : int
        Lags always summed before the zero crossing may stop the sum.

    Returns
    -------
    float
        g; 1 for a constant series (no fluctuation to correlate).
    """
    a = _series(x, "x")
    if np.all(a == a[0]):
        return 1.0
    return float(_timeseries().statistical_inefficiency(a, fast=False, mintime=mintime))


def block_sem(x, n_blocks: int = 8) -> float:
    """Standard error of the mean by block averaging: sd of ``n_blocks`` block means / sqrt(n_blocks).

    Blocks of equal length from the end of the series (the leading remainder is
    dropped); valid once the blocks are longer than the correlation time.
    """
    a = _series(x, "x", min_len=2 * int(n_blocks))
    if n_blocks < 2:
        raise MeasureError(f"n_blocks: expected >= 2, got {n_blocks}")
    m = a.size // n_blocks
    means = a[a.size - m * n_blocks:].reshape(n_blocks, m).mean(axis=1)
    return float(np.std(means, ddof=1) / math.sqrt(n_blocks))


def mser(x, batch: int = 5) -> int:
    """MSER truncation point (White 1997): the start that minimises the mean's squared error.

    The series is averaged in batches of ``batch`` values (MSER-5 by default);
    for each candidate start d over the first half of the batches,
    MSER(d) = sum_{i>=d} (b_i - mean_d)^2 / (n - d)^2; the minimiser, in values of
    ``x`` (a multiple of ``batch``), is returned.
    """
    a = _series(x, "x", min_len=2 * int(batch))
    if batch < 1:
        raise MeasureError(f"batch: expected >= 1, got {batch}")
    nb = a.size // batch
    b = a[:nb * batch].reshape(nb, batch).mean(axis=1)
    best, d_best = np.inf, 0
    for d in range(0, nb // 2 + 1):
        tail = b[d:]
        value = np.sum((tail - tail.mean()) ** 2) / tail.size ** 2
        if value < best:
            best, d_best = value, d
    return int(d_best * batch)


@dataclass(frozen=True)
class SteadyState:
    """The steady part of one series and its mean (see :func:`steady_state`).

    Attributes
    ----------
    start : int
        Index (into the series as given) of the first steady value.
    start_strain : float
        Axial strain there (NaN without a strain axis).
    mean, sd : float
        Mean and sample standard deviation (ddof 1) over the steady values.
    sem : float
        The mean's standard error with the autocorrelation, sd sqrt(g / n).
    g : float
        Statistical inefficiency of the steady values.
    n : int
        Steady values; ``n_eff`` = n / g.
    block_sem : float
        The mean's standard error by block averaging (8 blocks; NaN below 16 values).
    drift, drift_sem : float
        Change of a least-squares line over the steady window and its standard
        error (inflated by sqrt(g)): a steady state drifts by less than ~2 drift_sem.
    mser_start, mser_start_strain
        MSER-5's start, the cross-check of the equilibration detection.
    steady : bool
        The window holds at least ``min_frames`` values and its drift is below
        2 drift_sem (or below ``tolerance`` when one is given).
    method : str
        How ``start`` was found.
    """

    start: int
    start_strain: float
    mean: float
    sd: float
    sem: float
    g: float
    n: int
    n_eff: float
    block_sem: float
    drift: float
    drift_sem: float
    mser_start: int
    mser_start_strain: float
    steady: bool
    method: str

    def to_dict(self) -> dict:
        return asdict(self)


def steady_state(x, strain=None, *, method: str = "pymbar", min_frames: int = 10,
                 min_strain: float | None = None, tolerance: float | None = None) -> SteadyState:
    """Start of the steady state of one series, its mean and the mean's uncertainty.

    The start is pymbar's ``detect_equilibration`` (Chodera 2016: the start that
    maximises the number of uncorrelated samples (N - t0) / g(t0); every start
    tried up to N = 250, every (N // 250)-th beyond; ``fast=False``), or MSER-5
    with ``method="mser"``. A run's series (a transient then a plateau with
    fluctuations) is what the method is for; MSER is reported beside it as a
    cross-check. Trailing NaN (a member that ended
    early) are dropped; other NaN are an error.

    Parameters
    ----------
    x : (N,) array
        The series, frames in order.
    strain : (N,) array, optional
        Axial strain of the frames (for ``start_strain`` and ``min_strain``).
    method : {"pymbar", "mser"}
    min_frames : int, >= 3
        Fewest steady values for ``steady`` to be true.
    min_strain : float, optional
        Frames below this axial strain are never steady (e.g. before the peak).
    tolerance : float, optional
        Largest drift over the window still counted as steady (units of x);
        without it the drift must be within 2 drift_sem.
    """
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise MeasureError(f"x: expected shape (n,), got {a.shape}")
    last = np.flatnonzero(np.isfinite(a))
    n_valid = int(last[-1]) + 1 if last.size else 0
    a = a[:n_valid]
    eps = None
    if strain is not None:
        eps = np.asarray(strain, dtype=np.float64)
        if eps.shape != np.shape(x):
            raise MeasureError(f"strain: expected shape {np.shape(x)}, got {eps.shape}")
        eps = eps[:n_valid]
    if method not in ("pymbar", "mser"):
        raise MeasureError(f"method: expected 'pymbar' or 'mser', got {method!r}")
    if min_frames < 3:
        raise MeasureError(f"min_frames: expected >= 3, got {min_frames}")
    offset = 0
    if min_strain is not None:
        if eps is None:
            raise MeasureError("min_strain: needs strain")
        offset = int(np.searchsorted(eps, min_strain))
    a_use = _series(a[offset:], "x (finite part after min_strain)", min_len=2 * 5)
    ts = _timeseries()
    if np.all(a_use == a_use[0]):
        t0 = 0
    elif method == "pymbar":
        # every start up to 250 frames; beyond, every k-th (the search is O(N^2))
        t0 = int(ts.detect_equilibration(a_use, fast=False, nskip=max(1, a_use.size // 250))[0])
    else:
        t0 = mser(a_use)
    t_mser = mser(a_use)
    tail = a_use[t0:]
    n = tail.size
    g = statistical_inefficiency(tail) if n >= 2 else float("nan")
    sd = float(np.std(tail, ddof=1)) if n >= 2 else float("nan")
    sem = sd * math.sqrt(g / n) if n >= 2 else float("nan")
    if n >= 3:
        t = np.arange(n, dtype=np.float64)
        slope, _, _, _, se = _st.linregress(t, tail)
        drift, drift_sem = float(slope * (n - 1)), float(se * (n - 1) * math.sqrt(g))
    else:
        drift = drift_sem = float("nan")
    limit = tolerance if tolerance is not None else 2.0 * drift_sem
    steady = bool(n >= min_frames and np.isfinite(drift) and abs(drift) <= limit)
    start = offset + t0
    mstart = offset + t_mser
    return SteadyState(
        start=start, start_strain=float(eps[start]) if eps is not None else float("nan"),
        mean=float(tail.mean()), sd=sd, sem=float(sem), g=float(g), n=int(n),
        n_eff=float(n / g) if n >= 2 else float("nan"),
        block_sem=block_sem(tail) if n >= 16 else float("nan"),
        drift=drift, drift_sem=drift_sem, mser_start=mstart,
        mser_start_strain=float(eps[mstart]) if eps is not None else float("nan"),
        steady=steady, method="pymbar.timeseries.detect_equilibration" if method == "pymbar" else "MSER-5")


# --------------------------------------------------------------------------- groups

def tost(a, b, margin: float, paired: bool = False, alpha: float = 0.05) -> dict:
    """Equivalence of two groups within +-``margin`` by two one-sided t-tests (TOST).

    ``statsmodels.stats.weightstats.ttost_ind`` (Welch, unequal variances) or
    ``ttost_paired`` (values paired by position, e.g. replicates from one
    deposit). H0: |mean(a) - mean(b)| >= margin; equivalence is shown when the
    larger of the two one-sided p-values is below ``alpha`` (equivalently: the
    1 - 2 alpha confidence interval of the difference lies inside +-margin).

    Returns
    -------
    dict
        difference (mean a - mean b), ci (the 1 - 2 alpha interval), p (TOST
        p-value), equivalent (bool), n_a, n_b, test.
    """
    from statsmodels.stats.weightstats import CompareMeans, DescrStatsW, ttost_ind, ttost_paired

    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if margin <= 0:
        raise MeasureError(f"margin: expected > 0, got {margin}")
    if paired:
        keep = np.isfinite(a) & np.isfinite(b)
        a, b = a[keep], b[keep]
        if a.size < 2:
            raise MeasureError(f"a, b: paired TOST needs >= 2 complete pairs, got {a.size}")
        d = a - b
        if np.all(d == d[0]):
            p = 0.0 if abs(d[0]) < margin else 1.0
        else:
            p = float(ttost_paired(a, b, -margin, margin)[0])
        ci = DescrStatsW(d).tconfint_mean(alpha=2 * alpha)
        test = "statsmodels ttost_paired"
    else:
        a, b = a[np.isfinite(a)], b[np.isfinite(b)]
        if a.size < 2 or b.size < 2:
            raise MeasureError(f"a, b: TOST needs >= 2 values per group, got {a.size} and {b.size}")
        p = float(ttost_ind(a, b, -margin, margin, usevar="unequal")[0])
        ci = CompareMeans(DescrStatsW(a), DescrStatsW(b)).tconfint_diff(alpha=2 * alpha, usevar="unequal")
        test = "statsmodels ttost_ind (Welch)"
    return {"difference": float(a.mean() - b.mean()), "ci": [float(ci[0]), float(ci[1])], "p": p,
            "equivalent": bool(p < alpha), "n_a": int(a.size), "n_b": int(b.size), "margin": float(margin),
            "alpha": alpha, "test": test}


def tost_z(mean_a: float, se_a: float, mean_b: float, se_b: float, margin: float,
           alpha: float = 0.05) -> dict:
    """TOST from two estimates and their standard errors (normal approximation).

    For single runs, whose uncertainty is the autocorrelation-corrected standard
    error (and the measurement's systematics) rather than a replicate spread.
    """
    if margin <= 0:
        raise MeasureError(f"margin: expected > 0, got {margin}")
    d = float(mean_a - mean_b)
    se = math.hypot(se_a, se_b)
    if not np.isfinite(d) or not np.isfinite(se):
        p = float("nan")
        ci = [float("nan")] * 2
    elif se == 0:
        p = 0.0 if abs(d) < margin else 1.0
        ci = [d, d]
    else:
        p = float(max(_st.norm.sf((d + margin) / se), _st.norm.cdf((d - margin) / se)))
        z = _st.norm.ppf(1 - alpha)
        ci = [d - z * se, d + z * se]
    return {"difference": d, "ci": ci, "p": p, "equivalent": bool(p < alpha), "n_a": 1, "n_b": 1,
            "margin": float(margin), "alpha": alpha, "test": "z-TOST from per-run standard errors"}


def factor_anova(y, blocked: bool = False) -> dict:
    """F-test that a factor moves the mean: y (groups, replicates), NaN = missing.

    One-way (``blocked=False``; scipy.stats.f_oneway over each group's finite
    values) or a randomised complete block design (``blocked=True``: y_gr =
    mu + a_g + b_r + e, the replicate r a block, e.g. specimens trimmed from one
    deposit; replicates with a missing group are dropped). Returns F, p, df and
    the design; p is NaN when the within-group variance is zero or there are too
    few values.
    """
    y = np.asarray(y, dtype=np.float64)
    if y.ndim != 2:
        raise MeasureError(f"y: expected shape (groups, replicates), got {y.shape}")
    nan = {"F": float("nan"), "p": float("nan"), "df": [0, 0]}
    if blocked:
        y = y[:, np.all(np.isfinite(y), axis=0)]
        k, r = y.shape
        if k < 2 or r < 2:
            return dict(nan, design="blocks (replicates)")
        grand = y.mean()
        ss_a = r * np.sum((y.mean(axis=1) - grand) ** 2)
        ss_b = k * np.sum((y.mean(axis=0) - grand) ** 2)
        ss_e = np.sum((y - grand) ** 2) - ss_a - ss_b
        df_a, df_e = k - 1, (k - 1) * (r - 1)
        scale = max(np.sum((y - grand) ** 2), np.finfo(float).tiny)
        if ss_e <= 1e-24 * scale:       # no residual scatter: any factor effect is exact
            return dict(nan, df=[df_a, df_e], design="blocks (replicates)",
                        **({"F": float("inf"), "p": 0.0} if ss_a > 1e-24 * scale else {}))
        F = (ss_a / df_a) / (ss_e / df_e)
        return {"F": float(F), "p": float(_st.f.sf(F, df_a, df_e)), "df": [df_a, df_e],
                "design": "blocks (replicates)"}
    groups = [row[np.isfinite(row)] for row in y]
    groups = [g for g in groups if g.size]
    if len(groups) < 2 or sum(g.size for g in groups) <= len(groups):
        return dict(nan, design="one-way")
    if all(np.all(g == g[0]) for g in groups):   # no scatter within groups
        differ = len({float(g[0]) for g in groups}) > 1
        return dict(nan, design="one-way", **({"F": float("inf"), "p": 0.0} if differ else {}))
    res = _st.f_oneway(*groups)
    n = sum(g.size for g in groups)
    return {"F": float(res.statistic), "p": float(res.pvalue), "df": [len(groups) - 1, n - len(groups)],
            "design": "one-way"}


def split_strain(curves, strain, alpha: float = 0.05, blocked: bool = False,
                 min_strain: float = 0.0) -> dict:
    """Axial strain from which replicated curves of several groups differ, by a stated test.

    At every frame the groups' values are compared by :func:`factor_anova`
    (one-way, or in blocks of replicates); the curves have **split** at the first
    frame from which the p-value stays below ``alpha`` at every later frame
    (up to the last frame where every group has a value). Requiring the
    difference to persist guards against the single frames that reach alpha by
    chance among the many tested.

    Parameters
    ----------
    curves : (groups, replicates, frames) array, NaN = missing
    strain : (frames,) array, the frames' axial strain
    alpha : float, in (0, 1)
    blocked : bool
        Replicate r of every group shares its deposit (a block).
    min_strain : float
        Frames below it are not tested (e.g. the first, all-zero frame).

    Returns
    -------
    dict
        split_strain (NaN if the curves never split), first_significant_strain,
        p (frames,), F (frames,), alpha, design.
    """
    y = np.asarray(curves, dtype=np.float64)
    eps = np.asarray(strain, dtype=np.float64)
    if y.ndim != 3 or y.shape[2] != eps.size:
        raise MeasureError(f"curves: expected shape (groups, replicates, {eps.size}), got {y.shape}")
    if not 0 < alpha < 1:
        raise MeasureError(f"alpha: expected in (0, 1), got {alpha}")
    nf = eps.size
    p = np.full(nf, np.nan)
    F = np.full(nf, np.nan)
    design = "blocks (replicates)" if blocked else "one-way"
    for k in range(nf):
        if eps[k] < min_strain:
            continue
        res = factor_anova(y[:, :, k], blocked=blocked)
        p[k], F[k] = res["p"], res["F"]
    # the common range: frames where every group has at least one value
    have = np.all(np.any(np.isfinite(y), axis=1), axis=0)
    end = int(np.flatnonzero(have)[-1]) + 1 if have.any() else 0
    sig = (p < alpha)[:end]
    split = float("nan")
    if end and sig[-1]:
        k = end - 1
        while k > 0 and sig[k - 1]:
            k -= 1
        split = float(eps[k])
    first = np.flatnonzero(sig)
    nan = float("nan")
    return {"split_strain": split, "first_significant_strain": float(eps[first[0]]) if first.size else nan,
            "p": p, "F": F, "alpha": alpha, "design": design,
            "last_common_strain": float(eps[end - 1]) if end else nan,
            "test": f"F-test ({design}) at every frame; split where p < {alpha} from there to the "
                    "last common frame"}


def trend(x, y) -> dict:
    """Least-squares slope of y on x over the finite pairs, with its standard error and p-value (two-sided)."""
    x = np.asarray(x, dtype=np.float64).ravel()
    y = np.asarray(y, dtype=np.float64).ravel()
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if x.size < 3 or np.all(x == x[0]):
        return {"slope": float("nan"), "slope_se": float("nan"), "p": float("nan"), "n": int(x.size)}
    res = _st.linregress(x, y)
    return {"slope": float(res.slope), "slope_se": float(res.stderr), "p": float(res.pvalue), "n": int(x.size)}


# --------------------------------------------------------------------------- angles

def friction_angle(stress_ratio: float) -> float:
    """Mobilised friction angle, degrees, from a principal stress ratio R = sigma1/sigma3 >= 1.

    sin phi = (R - 1) / (R + 1).
    """
    R = float(stress_ratio)
    if not np.isfinite(R) or R < 1.0:
        raise MeasureError(f"stress_ratio: expected a finite value >= 1, got {stress_ratio}")
    return math.degrees(math.asin((R - 1.0) / (R + 1.0)))


def dilatancy_angle(rate: float) -> float:
    """Dilatancy angle, degrees, from r = d eps_v / d eps_a (compression positive, plane strain).

    With eps_v = eps_1 + eps_3 and the shear gamma = eps_1 - eps_3:
    sin psi = -d eps_v / d gamma = -r / (2 - r); dilation (r < 0) gives psi > 0.
    """
    r = float(rate)
    if not np.isfinite(r) or r >= 1.0 or r <= -1e12:
        raise MeasureError(f"rate: expected a finite d eps_v / d eps_a < 1, got {rate}")
    return math.degrees(math.asin(max(-1.0, min(1.0, -r / (2.0 - r)))))


def dilation_rate(volumetric_strain, axial_strain, window: float = 0.01) -> np.ndarray:
    """d eps_v / d eps_a at every frame, (N,): a local least-squares slope over ``window`` of strain.

    Savitzky-Golay first derivative (scipy.signal.savgol_filter, order 1, the
    odd number of frames nearest to ``window``, at least 3) on frames equally
    spaced in axial strain; trailing NaN (a member that ended early) stay NaN.
    """
    from scipy.signal import savgol_filter

    ev = np.asarray(volumetric_strain, dtype=np.float64)
    ea = np.asarray(axial_strain, dtype=np.float64)
    if ev.shape != ea.shape or ev.ndim != 1:
        raise MeasureError(f"volumetric_strain, axial_strain: expected equal shapes (n,), "
                           f"got {ev.shape}, {ea.shape}")
    out = np.full(ev.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(ev) & np.isfinite(ea))
    if ok.size < 3:
        return out
    n = ok[-1] + 1
    if not np.all(np.isfinite(ev[:n])):
        raise MeasureError("volumetric_strain: NaN before the last finite frame")
    step = float(np.median(np.diff(ea[:n])))
    if step <= 0:
        raise MeasureError("axial_strain: expected increasing values")
    w = max(3, int(round(window / step)) | 1)
    w = min(w, n if n % 2 else n - 1)
    if w < 3:
        return out
    out[:n] = savgol_filter(ev[:n], w, 1, deriv=1, delta=step)
    return out
