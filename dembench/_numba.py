"""The one place where numba options are set.

Every kernel in dembench is compiled with these options. ``fastmath`` stays off:
it would let LLVM assume that NaN and inf never occur, and the instability guard
depends on seeing them. ``cache`` stores compiled kernels beside the sources so
that only the first run pays the compile time.
"""

import types

import numba

JIT = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")
PARALLEL_JIT = dict(JIT, parallel=True)

njit = numba.njit(**JIT)
"""Decorator for serial kernels and the helpers they call."""

prange = numba.prange


def dual(fn):
    """Compile a kernel with ``prange`` loops twice: ``.parallel`` and ``.serial``.

    Starting a parallel region costs microseconds on an idle machine and
    milliseconds on a loaded one, which dominates small scenes; the serial
    variant runs the same arithmetic in the same order, so both give identical
    results. The serial copy gets its own qualified name because numba's cache
    keys compiled code by function name, not by compile options.
    """
    clone = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__ + "_serial",
                               fn.__defaults__, fn.__closure__)
    clone.__qualname__ = fn.__qualname__ + "_serial"
    clone.__doc__ = fn.__doc__
    return types.SimpleNamespace(parallel=numba.njit(**PARALLEL_JIT)(fn),
                                 serial=numba.njit(**JIT)(clone), __doc__=fn.__doc__)
