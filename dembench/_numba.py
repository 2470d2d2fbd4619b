"""The one place where numba options are set.

Every kernel in dembench is compiled with these options. ``fastmath`` stays off:
it would let LLVM assume that NaN and inf never occur, and the instability guard
depends on seeing them. ``cache`` stores compiled kernels beside the sources so
that only the first run pays the compile time.

numba keys a cached function on its own source file only, but kernels call, and
inline, ``@njit`` helpers from other modules (``kernels.py`` uses ``overlap.py``).
Importing this module therefore registers a cache locator that adds a digest of
every ``.py`` file of the package to the freshness stamp of each dembench
function: editing any of them invalidates all cached dembench kernels. The
locator only wraps numba's own ones, so the cache stays where numba would put it
(``NUMBA_CACHE_DIR``, ``__pycache__`` beside the source, or the user-wide cache
dir for a read-only tree), and a stale entry is overwritten in place rather than
left beside the fresh one (while the function's line number, part of the file
name, stays the same). Functions outside the package are not affected. An
explicit ``NUMBA_CACHE_LOCATOR_CLASSES`` replaces numba's locator list and so
also bypasses this one.
"""

import hashlib
import os
import types

import numba
from numba.core import caching

JIT = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")
PARALLEL_JIT = dict(JIT, parallel=True)

_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


def package_files(root=_PACKAGE_DIR):
    """The ``.py`` files (str) under ``root``, in a platform-independent order.

    ``__pycache__`` and hidden directories are skipped.
    """
    found = []
    for top, dirs, files in os.walk(root):
        dirs[:] = [d for d in dirs if d != "__pycache__" and not d.startswith(".")]
        found.extend(os.path.join(top, f) for f in files if f.endswith(".py"))
    return tuple(sorted(found, key=lambda p: os.path.relpath(p, root).split(os.sep)))


def package_digest(root=_PACKAGE_DIR):
    """Hex SHA-256 of the relative names and contents of ``package_files(root)``."""
    h = hashlib.sha256()
    for path in package_files(root):
        with open(path, "rb") as f:
            data = f.read()
        # Lengths delimit the records, so no two file sets hash alike.
        name = os.path.relpath(path, root).replace(os.sep, "/").encode()
        h.update(b"%d:%s%d:" % (len(name), name, len(data)))
        h.update(data)
    return h.hexdigest()


_CacheImpl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # renamed in 0.68

SOURCE_DIGEST = package_digest()
"""Digest of the package's sources when this module was imported.

Taken once: a kernel compiled later in the same process comes from modules
already loaded, so a file edited meanwhile must not lend it a fresh stamp.
"""


class PackageDigestLocator(caching._CacheLocator):
    """Cache locator for dembench functions: numba's choice, stricter stamp.

    Parameters
    ----------
    inner : numba.core.caching._CacheLocator
        The locator numba itself would have used for the function.
    """

    def __init__(self, inner):
        self._inner = inner

    def ensure_cache_path(self):
        self._inner.ensure_cache_path()

    def get_cache_path(self):
        return self._inner.get_cache_path()

    def get_disambiguator(self):
        return self._inner.get_disambiguator()

    def get_source_stamp(self):
        return self._inner.get_source_stamp(), SOURCE_DIGEST

    @classmethod
    def from_function(cls, py_func, py_file):
        path = os.path.abspath(py_file)
        if not path.startswith(_PACKAGE_DIR + os.sep):
            return None
        for other in _CacheImpl._locator_classes:
            if other is not cls:
                inner = other.from_function(py_func, py_file)
                if inner is not None:
                    return cls(inner)
        return None


# In place, so that every CacheImpl subclass sharing the list sees it; a
# reload replaces the previous copy of the class instead of stacking another.
_CacheImpl._locator_classes[:] = [PackageDigestLocator] + [
    c for c in _CacheImpl._locator_classes
    if (c.__module__, c.__qualname__) != (__name__, PackageDigestLocator.__qualname__)]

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
