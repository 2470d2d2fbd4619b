"""Checkpoints of a run: never the only copy of its progress, checked before they are trusted.

A run's checkpoint is the simulation's own ``.npz`` (``Simulation.save_checkpoint``)
with one more member, ``run_meta``: a JSON record of the run (frame index, step,
the digest of the resolved configuration, ...) written by the caller.

:func:`write_checkpoint` writes the new one under a temporary name
(``checkpoint.new.npz``), adds the record, syncs it and reads it back in full
(every member's CRC) before it rotates ``checkpoint.npz`` to
``checkpoint.prev.npz`` and puts the new one in its place: at any moment at
least one complete checkpoint is on disk. :func:`checkpoints` lists what a
folder holds, newest first, each with its record or the reason it cannot be
used (damaged, truncated, without a record).
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from .runfolder import RunFileError, check_room, fsync_dir

CHECKPOINT = "checkpoint.npz"
PREVIOUS = "checkpoint.prev.npz"
PARTIAL = "checkpoint.new.npz"
NAMES = (CHECKPOINT, PARTIAL, PREVIOUS)
META = "run_meta"


def read_meta(path) -> dict:
    """The run record of a checkpoint, after checking every member's CRC.

    Raises :class:`RunFileError` (what happened; the caller says what to do)
    for a missing, truncated or damaged file or one without a record.
    """
    path = Path(path)
    if not path.exists():
        raise RunFileError(path, "does not exist", "")
    try:
        with zipfile.ZipFile(path) as z:
            bad = z.testzip()
            if bad is not None:
                raise RunFileError(path, f"is damaged: member {bad!r} fails its CRC check", "")
            if META + ".npy" not in z.namelist():
                raise RunFileError(path, "holds no run record (it was not written by a run of "
                                         "experiments/biaxial.py)", "")
            with z.open(META + ".npy") as fh:
                text = str(np.lib.format.read_array(fh, allow_pickle=False))
        return json.loads(text)
    except RunFileError:
        raise
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        raise RunFileError(path, f"is damaged or truncated ({type(exc).__name__}: {exc})", "") \
            from None


def write_checkpoint(save, folder, meta: dict) -> Path:
    """Write a checkpoint of the run in ``folder`` through ``save(path)``, keeping the previous.

    ``save`` writes the simulation's checkpoint to the path it is given; ``meta``
    (JSON-serialisable) becomes its ``run_meta`` record. Returns the path of the
    new checkpoint (``folder/checkpoint.npz``). A failure (disk full, ...) leaves
    the checkpoints that were there untouched and raises :class:`RunFileError`.
    """
    folder = Path(folder)
    new, cur = folder / PARTIAL, folder / CHECKPOINT
    check_room(new, cur.stat().st_size if cur.exists() else 1 << 20, "a checkpoint")
    try:
        save(new)
        buf = io.BytesIO()
        np.lib.format.write_array(buf, np.array(json.dumps(meta, sort_keys=True)),
                                  allow_pickle=False)
        with zipfile.ZipFile(new, "a") as z:
            z.writestr(META + ".npy", buf.getvalue())
        with open(new, "rb+") as fh:
            os.fsync(fh.fileno())
    except OSError as exc:
        for p in (new, new.with_name(new.name + ".tmp")):
            p.unlink(missing_ok=True)
        raise RunFileError(new, f"writing the checkpoint failed ({exc}); the previous "
                                f"checkpoints are untouched", "Free space on that disk") \
            from exc
    read_meta(new)
    if cur.exists():
        os.replace(cur, folder / PREVIOUS)
    os.replace(new, cur)
    fsync_dir(folder)
    return cur


def checkpoints(folder) -> list:
    """[(path, record or None, problem or None)] of the checkpoints in ``folder``, newest first.

    Usable ones (record, no problem) are sorted by their record's ``frame``,
    unusable ones follow with the reason.
    """
    folder = Path(folder)
    good, bad = [], []
    for name in NAMES:
        p = folder / name
        if not p.exists():
            continue
        try:
            good.append((p, read_meta(p), None))
        except RunFileError as exc:
            bad.append((p, None, exc.what))
    good.sort(key=lambda c: -int(c[1].get("frame", -1)))
    return good + bad
