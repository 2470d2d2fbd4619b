"""Input validation and xarray construction shared by the measure modules.

Public functions validate here and hand plain float64 / int64 arrays to the
private numba kernels, so the kernels never see lists, views of the wrong
dtype or non-finite values.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from dembench.checks import check_range

XY = ["x", "y"]


class MeasureError(ValueError):
    """Invalid input to a dembench.measure function; the message names the parameter."""


def as_points(a, name: str, n: int | None = None, allow_nan: bool = False) -> np.ndarray:
    """(n, 2) float64 C-contiguous copy-or-view of ``a``."""
    try:
        p = np.ascontiguousarray(a, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MeasureError(f"{name}: expected a numeric array of shape (n, 2) ({exc})") from None
    if p.ndim != 2 or p.shape[1] != 2:
        raise MeasureError(f"{name}: expected shape (n, 2), got {p.shape}")
    if n is not None and p.shape[0] != n:
        raise MeasureError(f"{name}: expected {n} rows, got {p.shape[0]}")
    if not allow_nan and not np.all(np.isfinite(p)):
        raise MeasureError(f"{name}: values must be finite (found NaN or inf)")
    return p


def as_vector(a, name: str, n: int | None = None, allow_nan: bool = False) -> np.ndarray:
    """(n,) float64 array."""
    try:
        v = np.ascontiguousarray(a, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MeasureError(f"{name}: expected a numeric array of shape (n,) ({exc})") from None
    if v.ndim != 1:
        raise MeasureError(f"{name}: expected shape (n,), got {v.shape}")
    if n is not None and v.shape[0] != n:
        raise MeasureError(f"{name}: expected {n} values, got {v.shape[0]}")
    if not allow_nan and not np.all(np.isfinite(v)):
        raise MeasureError(f"{name}: values must be finite (found NaN or inf)")
    return v


def as_index(a, name: str, n_items: int, shape_tail: tuple = ()) -> np.ndarray:
    """Integer array of indices in [0, n_items), with trailing shape ``shape_tail``."""
    arr = np.asarray(a)
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        if not np.issubdtype(arr.dtype, np.floating) or not np.all(arr == np.round(arr)):
            raise MeasureError(f"{name}: expected integer indices, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.int64)
    want = len(shape_tail) + 1
    if arr.ndim != want or tuple(arr.shape[1:]) != tuple(shape_tail):
        raise MeasureError(f"{name}: expected shape (n{''.join(', ' + str(s) for s in shape_tail)}), "
                           f"got {arr.shape}")
    if arr.size and (arr.min() < 0 or arr.max() >= n_items):
        raise MeasureError(f"{name}: indices must be in [0, {n_items - 1}], "
                           f"got range [{arr.min()}, {arr.max()}]")
    return arr


def as_bool(a, name: str, n: int) -> np.ndarray:
    arr = np.asarray(a)
    if arr.dtype != np.bool_:
        raise MeasureError(f"{name}: expected a boolean array, got dtype {arr.dtype}")
    if arr.shape != (n,):
        raise MeasureError(f"{name}: expected shape ({n},), got {arr.shape}")
    return np.ascontiguousarray(arr)


def check_scalar(x, name: str, low: float | None = None, high: float | None = None,
                 low_inclusive: bool = True, high_inclusive: bool = True,
                 integer: bool = False) -> float:
    """``dembench.checks.check_range`` raising MeasureError; returns ``x`` as float/int."""
    return check_range(name, x, low, high, low_open=not low_inclusive,
                       high_open=not high_inclusive, integer=integer, error=MeasureError)


def check_choice(x, name: str, choices) -> str:
    if x not in choices:
        raise MeasureError(f"{name}: {x!r} is not one of {sorted(choices)}")
    return x


def da(values, dims, units: str, long_name: str, coords=None, **attrs) -> xr.DataArray:
    """A DataArray with CF-style ``units`` and ``long_name`` attributes."""
    coords = dict(coords or {})
    for d in dims:
        if d in ("xy", "i", "j") and d not in coords:
            coords[d] = XY
    return xr.DataArray(np.asarray(values), dims=dims, coords={k: v for k, v in coords.items() if k in dims},
                        attrs={"units": units, "long_name": long_name, **attrs})


def tensor_da(values, lead_dims, units: str, long_name: str, coords=None, **attrs) -> xr.DataArray:
    """DataArray for (..., 2, 2) tensors with row/column dims ``i``/``j``."""
    return da(values, tuple(lead_dims) + ("i", "j"), units, long_name, coords, **attrs)
