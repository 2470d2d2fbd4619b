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

How kernels run: ``dual`` compiles a kernel with ``prange`` loops as a parallel
and a serial variant (bitwise the same results); ``OneThread`` runs the parallel
variant on one thread and ``ThreadChoice`` picks one thread or all for a whole
step by measured wall time, probing all threads rarely while ``free_cores`` finds
other processes on the cores (``kernels.step_kernels`` says which a simulation
gets). Importing this module sets ``OMP_WAIT_POLICY=PASSIVE`` and
``GOMP_SPINCOUNT=1000`` unless either is set.
"""

import contextlib
import hashlib
import os
import time
import types

# Before numba starts its OpenMP pool: how long an idle OpenMP thread spins before it
# sleeps. libgomp's default (300,000 spins, milliseconds) keeps idle workers spinning
# against every other runnable thread, this process's own one-thread kernels
# included: with one other busy process on a 2-core machine the parallel kernels ran
# at 0.4-0.7 x one thread. Sleeping at once (PASSIVE) pays a wake-up at every
# parallel region instead (~40 us for an empty region, four regions a step): two
# threads gave 1.2-1.6 x one at 1500-4500 pentagons on idle cores. 1000 spins (20-40 us
# here) bridge the Python between the regions of a step (an empty region then costs
# 2.5 us): 1.9 x idle, and the default kernels under load as with PASSIVE
# (BENCHMARKS.md, benchmarks/spin_count.py). PASSIVE stays for other OpenMP runtimes;
# libgomp takes the spin count over it, so a user's own wait policy leaves both alone.
# Both are read when numba first starts its threads: before the first parallel kernel.
if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
    os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
    os.environ["GOMP_SPINCOUNT"] = "1000"

import numba  # noqa: E402
from numba.core import caching  # noqa: E402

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

njit_inline = numba.njit(**JIT, inline="always")
"""``njit`` for helpers inlined into their callers before LLVM sees them, so that a caller's
constant arguments (a loop count) reach the helper's loops and let them be unrolled."""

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


class OneThread:
    """A ``dual`` kernel's parallel variant run on one thread.

    numba compiles the body of a ``prange`` loop into faster code than the
    same loop in the serial clone (0.72-0.83 x its time for ``pair_forces`` on
    the shipped specimen, 0.8 x for a whole step; the cause is not known): on
    one thread the parallel variant is the better serial kernel, at the cost
    of two ``numba.set_num_threads`` calls (microseconds), so it serves large
    scenes. Results are the same either way.
    """

    def __init__(self, kernel):
        self._kernel = kernel.parallel

    def __call__(self, *args):
        before = numba.get_num_threads()
        if before == 1:
            return self._kernel(*args)
        numba.set_num_threads(1)
        try:
            return self._kernel(*args)
        finally:
            numba.set_num_threads(before)


LOADAVG = "/proc/loadavg"
OWN_TASKS = "/proc/self/task"


def free_cores():
    """Cores that no other process's thread is runnable on now, as far as ``/proc`` tells.

    ``os.cpu_count()`` less the kernel's count of runnable threads (``/proc/loadavg``)
    that are not this process's. The count is read up to three times and the least
    kept, so that a process started and ended between reads is not counted; a read
    that leaves two cores free, counting the reader as this process's only runnable
    thread, ends it early (then the value is a lower bound). System-wide: in a
    container sharing a larger host, or under a CPU affinity or quota, the count is
    the host's, as is ``os.cpu_count()``; this process's own threads that are not
    numba's count as its own, not as load.

    Returns
    -------
    int, or None where ``/proc`` cannot be read (not Linux)
    """
    cores = os.cpu_count() or 1
    try:
        runnable = None
        for _ in range(3):
            now = _runnable_threads()
            runnable = now if runnable is None else min(runnable, now)
            if cores - (runnable - 1) >= 2:          # the reader itself is runnable
                return cores - max(runnable - 1, 0)
        own = _own_runnable_threads()
    except (OSError, ValueError, IndexError):
        return None
    return cores - max(runnable - own, 0)


def _runnable_threads():
    with open(LOADAVG, "rb") as f:
        return int(f.read().split()[3].split(b"/")[0])


def _own_runnable_threads():
    n = 0
    for task in os.listdir(OWN_TASKS):
        try:
            with open(os.path.join(OWN_TASKS, task, "stat"), "rb") as f:
                stat = f.read()
        except OSError:         # the thread has ended
            continue
        # the state follows the command name, which is in parentheses and may hold spaces
        n += stat[stat.rindex(b")") + 2:][:1] == b"R"
    return n


class ThreadChoice:
    """One choice for all step kernels of a simulation: one thread or all, by measured time.

    Both ways give bitwise identical results, so the choice changes the wall time
    only. Parallel kernels win on idle cores and lose badly when another process
    holds one: a preempted worker stalls a parallel region, at random and for up
    to a scheduler slice. So the choice is made on whole steps and on mean times
    (a median of a few calls per kernel hid the stalls, which are the cost, and a
    step that mixed the two ways paid the stalls of its parallel kernels without
    their gain: 0.46 x the serial speed under load, BENCHMARKS.md). Every
    ``period`` steps the other way runs for ``PROBE`` steps, then the chosen way
    again for ``PROBE`` steps; the other way wins if its mean step time is below
    the mean of the chosen way's steps before and after it, which cancels a drift
    of the machine's speed during the probe; all threads must be faster than one
    by ``MARGIN`` (under a competing process on 2 cores the two ways ran within
    10 % of each other, and one thread then leaves a core to the other process).
    The first step of each window is not counted (it pays for the switch), nor
    the first step of all (it loads the kernels). A probe is given up as soon as
    its steps, the switching one included, have cost ``SLOWER`` x the chosen way's
    last ``PROBE`` steps (a collapsed parallel step under load took 20-50 x a
    serial one). A probe that leaves the choice as it was, or finds one way
    ``SLOWER`` x slower, doubles the period, up to ``MAX_PERIOD`` steps: a way
    1.1-1.33 x slower was otherwise probed every ``PERIOD`` steps, up to ~2 % of a
    run. A chosen way whose last ``PROBE`` steps took ``SLOWER`` x its mean when
    chosen (a load has come), or ``MARGIN`` x the other way's steps when it last
    lost, is probed against the other way again after ``PERIOD`` steps, whatever
    the period has grown to.

    While one thread is chosen and other processes leave fewer than two cores free
    (``free_cores``), a probe of all threads that falls due is put off (the cores
    asked again after ``PERIOD`` steps or ``CHECK_INTERVAL`` seconds, the longer),
    up to ``MAX_PERIOD`` steps since the last probe, twice that after a probe on a
    busy machine that lost, and so on up to ``BUSY_MAX_PERIOD`` (back to
    ``MAX_PERIOD`` when the choice changes); a choice made on such a machine starts
    with one thread. A probe under load can lose tens of steps' worth of time in
    one step whose parallel region a preempted worker stalls, so under a steady
    load the probes become rare; a probe that was put off comes at the first check
    that finds the cores free. The probes stay because the count of runnable
    threads does not know a ``nice``d process, which all threads beat.

    ``Simulation.advance`` brackets each step with ``start_step`` and
    ``end_step`` (``abort_step`` if the step raised); the kernels made by
    ``kernel`` add their wall time in between. The one-thread way sets numba's
    thread count in ``start_step``, not around every kernel, so whatever runs
    inside that step (the neighbour scan included) runs on one thread; ``end_step``
    restores it, except inside ``holding()`` (``Simulation.run``), which restores
    it when it ends: setting and restoring cost ~2.3 us, ~0.4 % of a
    1500-pentagon step.

    Parameters
    ----------
    free_cores : callable () -> int or None, optional
        Cores no other process is running on now; default (None): ``free_cores``,
        looked up when called.

    Attributes
    ----------
    parallel : bool, the way chosen
    running_parallel : bool, the way the kernels run now (the other one while probing)
    """

    PROBE = 8
    PERIOD = 100
    MAX_PERIOD = 1600
    BUSY_MAX_PERIOD = 16 * MAX_PERIOD
    CHECK_INTERVAL = 0.25
    SLOWER = 1.5
    MARGIN = 1.1

    def __init__(self, free_cores=None):
        self._free_cores = free_cores
        self.parallel = self.running_parallel = not self._cores_taken()
        self._elapsed = 0.0
        self._before = []           # the chosen way's last PROBE steps
        self._probe = []
        self._after = []
        self._phase = "run"         # run -> probe -> confirm -> run
        self._skip = True           # the first step loads (or compiles) the kernels
        self._probe_cost = 0.0
        self._chosen = float("inf")     # mean step time of the chosen way when chosen
        self._loser = float("inf")      # mean step time of the other way when it last lost
        # the first probe after PROBE steps; on a busy machine, of all threads, after MAX_PERIOD
        self._since = self.PERIOD - self.PROBE if self.parallel else 0
        self._period = self.PERIOD
        self._next_check = 0        # steps since the last probe before free_cores is asked again
        self._busy_period = self.MAX_PERIOD     # steps between probes while cores are taken
        self._in_step = False
        self._held = False
        self._restore = 0           # the thread count the one-thread way replaced, or 0

    def _cores_taken(self):
        """Whether other processes leave fewer than two cores free now (False if unknown)."""
        free = (self._free_cores or free_cores)()
        return free is not None and free < 2

    def kernel(self, kernel):
        """A callable running the ``dual`` kernel ``kernel`` the way chosen now."""
        return _Chosen(kernel, self)

    @contextlib.contextmanager
    def holding(self):
        """Keep the one-thread way's thread count from step to step until the block ends.

        Whatever runs between the steps of the block (``Simulation.run``'s triggers)
        runs on the count of the way the last step ran. A thread count set in the
        block is replaced by the one before it when the block ends.

        Yields
        ------
        ThreadChoice, this one
        """
        held, self._held = self._held, True
        try:
            yield self
        finally:
            self._held = held
            if not held:
                self._release()

    def _release(self):
        if self._restore:
            numba.set_num_threads(self._restore)
            self._restore = 0

    def start_step(self):
        self._elapsed = 0.0
        self._in_step = True
        if self.running_parallel:
            self._release()
        elif not self._restore:
            before = numba.get_num_threads()
            if before != 1:
                self._restore = before
                numba.set_num_threads(1)

    def abort_step(self):
        """End a step that raised: restore the thread count, count nothing."""
        self._in_step = False
        self._release()

    def end_step(self):
        self._in_step = False
        if not self._held:
            self._release()
        t, self._elapsed = self._elapsed, 0.0
        if self._phase == "probe":
            self._probe_cost += t
            if self._probe_cost > self.SLOWER * sum(self._before):
                self._give_up()
                return
        if self._skip:
            self._skip = False
        elif self._phase == "probe":
            self._probe.append(t)
            if len(self._probe) == self.PROBE:
                self._switch("confirm", self.parallel)
        elif self._phase == "confirm":
            self._after.append(t)
            if len(self._after) == self.PROBE:
                self._decide()
        else:
            self._before.append(t)
            if len(self._before) > self.PROBE:
                del self._before[0]
            self._since += 1
            if len(self._before) == self.PROBE and (
                    self._since >= self._period or self._since >= self.PERIOD
                    and sum(self._before) > self.PROBE * min(self.SLOWER * self._chosen,
                                                             self.MARGIN * self._loser)):
                if not self.parallel:
                    if self._since < self._next_check:
                        return
                    if self._cores_taken():
                        if self._since < self._busy_period:
                            # asked again after PERIOD steps or CHECK_INTERVAL s, the longer,
                            # but not after the busy period's probe
                            mean = sum(self._before) / self.PROBE
                            wait = int(self.CHECK_INTERVAL / mean) if mean > 0.0 else 0
                            self._next_check = min(self._since + max(self.PERIOD, wait),
                                                   self._busy_period)
                            return
                        # the next probe on a busy machine later still, unless this one wins
                        self._busy_period = min(2 * self._busy_period, self.BUSY_MAX_PERIOD)
                self._probe, self._after, self._probe_cost = [], [], 0.0
                self._switch("probe", not self.parallel)

    def _switch(self, phase, parallel):
        self._phase = phase
        self._skip = parallel != self.running_parallel
        self.running_parallel = parallel

    def _give_up(self):
        """End a probe that has cost more than SLOWER x the chosen way's PROBE steps."""
        self._period = min(2 * self._period, self.MAX_PERIOD)
        self._since = self._next_check = 0
        self._chosen = sum(self._before) / self.PROBE
        self._loser = float("inf")      # known only to exceed SLOWER x the chosen way's
        self._switch("run", self.parallel)

    def _decide(self):
        now = (sum(self._before) + sum(self._after)) / (2 * self.PROBE)
        other = sum(self._probe) / self.PROBE
        ratio = max(now, other) / max(min(now, other), 1e-12)
        self._since = self._next_check = 0
        # all threads must win by MARGIN: at about equal speed one thread leaves a core free
        margin = 1.0 / self.MARGIN if self.parallel else self.MARGIN
        switch = other * margin < now
        self._period = self.PERIOD if switch and ratio <= self.SLOWER \
            else min(2 * self._period, self.MAX_PERIOD)
        if switch:
            self.parallel = not self.parallel
            self._busy_period = self.MAX_PERIOD
            self._before, self._chosen, self._loser = self._probe, other, now
            self._switch("run", self.parallel)
        else:
            self._before, self._chosen, self._loser = self._after, now, other
            self._phase = "run"


class _Chosen:
    """A ``dual`` kernel run the way its ``ThreadChoice`` runs now, timed for it."""

    def __init__(self, kernel, choice):
        self._parallel = kernel.parallel
        self._one_thread = OneThread(kernel)   # for calls outside a step
        self.choice = choice

    def __call__(self, *args):
        c = self.choice
        # inside a step the thread count is already the way's (ThreadChoice.start_step)
        kernel = self._parallel if c.running_parallel or c._in_step else self._one_thread
        t = time.perf_counter()
        out = kernel(*args)
        c._elapsed += time.perf_counter() - t
        return out


def runs_parallel(kernel) -> bool:
    """Whether ``kernel`` (a variant of a ``dual`` kernel, a ``OneThread``, a kernel of a
    ``ThreadChoice``, or a wrapper of one that names it as ``__wrapped__``) runs on more
    than one thread; for a ``ThreadChoice`` the way chosen, not the way a probe runs
    (a neighbour scan told False during a probe of all threads runs serial; told True
    during a probe of one thread, it runs its parallel variant on one thread)."""
    if isinstance(kernel, _Chosen):
        return kernel.choice.parallel
    if isinstance(kernel, OneThread):
        return False
    options = getattr(kernel, "targetoptions", None)
    if options is None and getattr(kernel, "__wrapped__", None) is not None:
        return runs_parallel(kernel.__wrapped__)
    return bool((options or {}).get("parallel"))
