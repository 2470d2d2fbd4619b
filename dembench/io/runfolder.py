"""A run folder belongs to one run: its lock, its faults, the room left for its files.

:class:`RunLock`
    An exclusive lock on ``<folder>/.lock`` (the ``filelock`` package: an OS
    ``flock``, released by the kernel when the holder dies, so a killed run never
    leaves a lock that blocks) taken before any other file of the run is
    opened. The holder writes its pid, host, start time and command line to
    ``<folder>/.lock.json``; a second process is refused with them and touches
    nothing else. A holder record left by a process that is gone is a *stale*
    lock: it is reported (the run it belonged to was interrupted) and taken over.
:class:`RunFileError`
    A fault in one of a run's files, with a message in three parts: the file,
    what happened, what to do.
:func:`check_room`
    Before a file grows: enough free space on its disk and below the file-size
    limit (``ulimit -f``)? A netCDF/HDF5 file whose write fails half way is
    unreadable afterwards, all its frames with it, so the writers refuse to
    start a frame that may not fit rather than find out in the middle of it.
:func:`config_digest`, :func:`config_differences`
    The hash of a resolved configuration (stored in a run's checkpoint and
    files) and the keys in which two configurations differ.
"""

from __future__ import annotations

import datetime
import errno
import hashlib
import json
import os
import shutil
import socket
import sys
from pathlib import Path

LOCK_NAME = ".lock"
HOLDER_NAME = ".lock.json"

#: free space kept on a disk beyond what the next write needs, bytes
DISK_MARGIN = 16 << 20


class RunFileError(RuntimeError):
    """A fault in a run's file. ``path``, ``what`` happened and what ``todo``."""

    def __init__(self, path, what: str, todo: str):
        self.path, self.what, self.todo = Path(path), what, todo
        super().__init__(f"{path}: {what}. {todo}")


class RunFolderBusy(RunFileError):
    """The run folder is held by another live process."""


class DiskFullError(RunFileError):
    """A file would not fit on its disk (or under the file-size limit); nothing was written."""


# --------------------------------------------------------------------------- the lock

def _pid_alive(pid: int) -> bool:
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:      # alive, another user's
        return True
    return True


def describe_holder(holder: dict | None) -> str:
    if not holder:
        return "another process (no holder record)"
    return (f"pid {holder.get('pid')} on {holder.get('host')} since {holder.get('started')} "
            f"({' '.join(holder.get('command', []))})")


class RunLock:
    """Exclusive hold of a run folder (see the module docstring). A context manager.

    Attributes after :meth:`acquire`: ``stale`` -- the holder record of an earlier
    process that ended without releasing the folder (a killed run), or None.
    """

    def __init__(self, folder):
        self.folder = Path(folder)
        self.stale = None
        self._lock = None

    @property
    def holder_path(self) -> Path:
        return self.folder / HOLDER_NAME

    def read_holder(self) -> dict | None:
        try:
            return json.loads(self.holder_path.read_text())
        except (OSError, ValueError):
            return None

    def acquire(self) -> "RunLock":
        from filelock import FileLock, Timeout

        self.folder.mkdir(parents=True, exist_ok=True)
        lock = FileLock(str(self.folder / LOCK_NAME), timeout=0)
        try:
            lock.acquire()
        except Timeout:
            raise RunFolderBusy(self.folder, f"in use by {describe_holder(self.read_holder())}",
                                "Nothing in it was touched. Wait for that run to end (or stop "
                                "it), or give this run another folder (hydra.run.dir=...)") \
                from None
        self._lock = lock
        previous = self.read_holder()
        host = socket.gethostname()
        if previous and previous.get("pid") != os.getpid():
            if previous.get("host") != host or not _pid_alive(previous["pid"]):
                self.stale = previous
        from ._netcdf import write_json_atomic

        write_json_atomic(self.holder_path, dict(
            pid=os.getpid(), host=host, command=list(sys.argv),
            started=datetime.datetime.now().isoformat(timespec="seconds")))
        return self

    def release(self):
        if self._lock is None:
            return
        try:
            self.holder_path.unlink(missing_ok=True)
        finally:
            self._lock.release()
            self._lock = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


# --------------------------------------------------------------------------- room on the disk

def _fsize_limit() -> float:
    try:
        import resource
    except ImportError:          # not on this platform
        return float("inf")
    soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    return float("inf") if soft == resource.RLIM_INFINITY else float(soft)


def check_room(path, nbytes: int, what: str, margin: int = DISK_MARGIN):
    """Raise :class:`DiskFullError` unless ``nbytes`` more (twice, for safety) fit.

    ``path`` is the file that will grow (it need not exist yet); ``what`` says
    what is about to be written, for the message.
    """
    path = Path(path)
    need = 2 * int(nbytes)
    size = path.stat().st_size if path.exists() else 0
    limit = _fsize_limit()
    if size + need > limit:
        raise DiskFullError(path, f"{what} ({need / 1e6:.2f} MB with reserve) would take the file "
                                  f"past the file-size limit of {limit / 1e6:.2f} MB (ulimit -f); "
                                  f"nothing was written, the file is intact",
                            "Raise the limit")
    free = shutil.disk_usage(path.parent).free
    if free < need + margin:
        raise DiskFullError(path, f"no room for {what}: {free / 1e6:.1f} MB free on its disk, "
                                  f"{(need + margin) / 1e6:.1f} MB needed (with reserve); "
                                  f"nothing was written, the file is intact",
                            "Free space on that disk")


def is_disk_full(exc: BaseException) -> bool:
    return isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)


# --------------------------------------------------------------------------- configurations

def file_digest(path) -> str:
    """sha256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def config_digest(text: str) -> str:
    """sha256 (hex) of a resolved configuration's text."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _flatten(node, prefix=""):
    if isinstance(node, dict):
        out = {}
        for k, v in node.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: node}


class _Absent:
    def __repr__(self):
        return "(absent)"


ABSENT = _Absent()


def config_differences(a: dict, b: dict) -> list[tuple[str, object, object]]:
    """(key, value in a, value in b) for every dotted key whose values differ (ABSENT: no key)."""
    fa, fb = _flatten(a), _flatten(b)
    return [(k, fa.get(k, ABSENT), fb.get(k, ABSENT)) for k in sorted(set(fa) | set(fb))
            if fa.get(k, ABSENT) != fb.get(k, ABSENT)]


def fsync_dir(folder):
    """Make the renames in ``folder`` durable (no-op where directories cannot be opened)."""
    try:
        fd = os.open(os.fspath(folder), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
