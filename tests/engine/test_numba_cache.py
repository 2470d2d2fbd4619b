"""The package digest behind the kernel cache (D5); no compilation, well under a second.

The end-to-end check (edit overlap.py, rerun, get the new value) is
``test_editing_overlap_py_invalidates_the_compiled_kernels`` in tests/stability.
"""

import os

from numba.core import caching

from dembench import _numba
from dembench.engine import kernels as K
from dembench.measure import masks


def write(path, text, mtime):
    path.write_text(text)
    os.utime(path, ns=(mtime, mtime))     # explicit, so coarse clocks cannot alias states


def test_digest_is_stable_and_follows_the_contents_of_every_py_file(tmp_path):
    root = tmp_path / "pkg"
    (root / "sub" / "__pycache__").mkdir(parents=True)
    write(root / "a.py", "x = 1\n", 10**18)
    write(root / "sub" / "b.py", "y = 2\n", 10**18)
    write(root / "sub" / "__pycache__" / "c.py", "z = 3\n", 10**18)
    write(root / "notes.txt", "n\n", 10**18)
    root = str(root)
    first = _numba.package_digest(root)
    assert _numba.package_digest(root) == first
    assert [os.path.relpath(p, root) for p in _numba.package_files(root)] == [
        "a.py", os.path.join("sub", "b.py")]

    write(tmp_path / "pkg" / "sub" / "b.py", "y = 3\n", 10**18 + 1)     # same size, new text
    edited = _numba.package_digest(root)
    assert edited != first
    write(tmp_path / "pkg" / "sub" / "b.py", "y = 2\n", 10**18 + 2)     # contents, not mtime
    assert _numba.package_digest(root) == first

    write(tmp_path / "pkg" / "sub" / "__pycache__" / "c.py", "z = 4\n", 10**18 + 3)
    write(tmp_path / "pkg" / "notes.txt", "m\n", 10**18 + 3)
    assert _numba.package_digest(root) == first


def test_package_kernels_carry_the_digest_and_stay_where_numba_puts_them():
    locators = caching.CacheImpl._locator_classes if hasattr(caching, "CacheImpl") \
        else caching._CacheImpl._locator_classes
    assert locators.count(_numba.PackageDigestLocator) == 1
    for kernel in (K.contact_law, K.kick_drift.serial, K.kick_drift.parallel,
                   next(v for v in vars(masks).values() if hasattr(v, "py_func"))):
        locator = kernel._cache._impl.locator
        assert isinstance(locator, _numba.PackageDigestLocator)
        stamp, digest = locator.get_source_stamp()
        assert digest == _numba.package_digest()
        py_file = kernel.py_func.__code__.co_filename
        plain = next(filter(None, (c.from_function(kernel.py_func, py_file)
                                   for c in locators if c is not _numba.PackageDigestLocator)))
        assert locator.get_cache_path() == plain.get_cache_path()
        assert stamp == plain.get_source_stamp()
    bases = {k._cache._impl.filename_base for k in (K.kick_drift.serial, K.kick_drift.parallel)}
    assert len(bases) == 2                # dual(): the clones do not share cache files


def test_functions_outside_the_package_are_left_to_numba():
    def f():
        return 1
    assert _numba.PackageDigestLocator.from_function(f, __file__) is None


def test_dual_kernels_compile_one_parallel_and_one_serial_variant():
    # ee538c0 compiled both variants serially for a session: results stayed
    # identical (as designed), so only the options show it
    assert K.pair_forces.parallel.targetoptions.get("parallel") is True
    assert not K.pair_forces.serial.targetoptions.get("parallel")
