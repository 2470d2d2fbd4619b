"""The one place where numba options are set.

Every kernel in dembench is compiled with these options. ``fastmath`` stays off:
it would let LLVM assume that NaN and inf never occur, and the instability guard
depends on seeing them. ``cache`` stores compiled kernels beside the sources so
that only the first run pays the compile time.
"""

import numba

JIT = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")
PARALLEL_JIT = dict(JIT, parallel=True)

njit = numba.njit(**JIT)
"""Decorator for serial kernels."""

njit_parallel = numba.njit(**PARALLEL_JIT)
"""Decorator for kernels with ``numba.prange`` loops (each iteration writes only its own rows)."""

prange = numba.prange
