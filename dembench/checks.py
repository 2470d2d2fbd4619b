"""The one range check of dembench: a bad value fails with its name and the allowed range.

Every public constructor and function validates its scalars through
``check_range`` (and ``check_vector`` for 2D vectors), so that messages read
alike everywhere::

    ContactDamping.restitution = 1.2: allowed range (0, 1]

``dembench.measure`` calls it through ``check_scalar`` (raising MeasureError), and
the experiments' configuration check collects its messages to list every violation.
"""

from __future__ import annotations

import math

import numpy as np


def interval(low=None, high=None, low_open=False, high_open=False) -> str:
    """The interval as text, e.g. ``(0, 1]`` or ``[0, inf)``."""
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    return (f"{'(' if low is None or low_open else '['}{lo}, "
            f"{hi}{')' if high is None or high_open else ']'}")


def check_range(name: str, value, low=None, high=None, low_open=False, high_open=False,
                integer=False, error=ValueError):
    """``value`` as a float (an int with ``integer``) if finite and inside the range.

    Parameters
    ----------
    name : the parameter's name as the user wrote it (e.g. ``"loading.sigma3"``)
    value : a real number; a bool or a string is refused, not converted
    low, high : bounds, None for none
    low_open, high_open : exclude the bound itself
    integer : require an integral value and return an int
    error : the exception class raised (a subclass of ValueError)
    """
    try:
        if isinstance(value, (bool, np.bool_, str, bytes)):
            raise TypeError
        v = float(value)
    except (TypeError, ValueError):
        raise error(f"{name} = {value!r}: must be a number") from None
    ok = math.isfinite(v) and (not integer or v.is_integer())
    if ok and low is not None:
        ok = v > low if low_open else v >= low
    if ok and high is not None:
        ok = v < high if high_open else v <= high
    if not ok:
        kind = "integers in " if integer else ""
        raise error(f"{name} = {value!r}: allowed range {kind}"
                    f"{interval(low, high, low_open, high_open)}")
    return int(v) if integer else v


def check_vector(name: str, value, error=ValueError) -> np.ndarray:
    """Two finite numbers as a float64 array (2,)."""
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.shape != (2,) or not np.all(np.isfinite(v)):
        raise error(f"{name} = {value!r}: must be two finite numbers")
    return v


def check_choice(name: str, value, choices, error=ValueError):
    """``value`` if it is one of ``choices``."""
    if value not in choices:
        raise error(f"{name} = {value!r}: allowed values {', '.join(map(repr, choices))}")
    return value
