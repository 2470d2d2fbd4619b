"""Checkpoints: a simulation's, bit for bit, and a run's, never the only copy of its progress.

Simulation checkpoints (format 2): one .npz file holding everything a run needs
to continue bit for bit: a JSON ``meta`` entry (format, dembench version, step,
time, dt, accumulated works, the walls' descriptions, the effects as dicts, the
Simulation settings, and each effect's scalars), the shape table
(``shapes.*``), ``shape_index`` and ``density``, the particle state (``pos``,
``ang``, ``vel``, ``spin``, ``force``, ``torque``, ...), the neighbour lists
with their tangential history (``_pairs``, ``_xi``, ...), the walls' arrays and
each effect's arrays (``Operation.state``). Files are written to a temporary
name, synced and renamed, so a crash leaves the previous checkpoint intact.

Run checkpoints (experiments/biaxial.py) are simulation checkpoints with one
more member, ``run_meta``: a JSON record of the run (frame index, step, the
digest of the resolved configuration, ...) written by the caller.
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
import time
import zipfile
from pathlib import Path

import numpy as np

from .. import __version__
from ..checks import check_range
from .runfolder import RunFileError, check_room, fsync_dir

FORMAT = 2
"""Version of the layout (2: friction work booked in the kicks)."""


def save_checkpoint(sim, path):
    """Write ``sim`` to ``path`` (.npz) atomically (temporary file, fsync, rename)."""
    path = os.fspath(path)
    arrays, state_meta = sim.checkpoint_state()
    shapes = sim.bodies.shapes
    meta = dict(format=FORMAT, version=__version__, kn=sim.kn, walls=sim.walls.specs(),
                effects=[op.config().to_dict() for op in sim.operations],
                settings=sim.settings(), **state_meta)
    tmp = path + ".tmp"
    with open(tmp, "wb") as fh:
        np.savez(fh, meta=np.array(json.dumps(meta)), shape_index=sim.bodies.shape,
                 density=sim.bodies.density,
                 **{f"shapes.{k}": v for k, v in vars(shapes).items()}, **arrays)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def read_checkpoint(path):
    """(meta dict, arrays dict) of a checkpoint file; refuses another format."""
    with np.load(os.fspath(path), allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        arrays = {k: z[k] for k in z.files}
    if meta.get("format", 1) != FORMAT:
        raise ValueError(f"checkpoint {os.fspath(path)!r}: format {meta.get('format', 1)}, "
                         f"this dembench reads format {FORMAT} only (written "
                         f"by dembench {meta.get('version', '?')}); rerun from the start")
    return meta, arrays


def load_checkpoint(path, dt: float | None = None, parallel: bool | None = None,
                    skin: float | None = None):
    """Rebuild the Simulation of a checkpoint; it continues exactly where it stopped.

    ``dt`` replaces the stored time step (e.g. to recover from an instability);
    ``parallel`` chooses the kernel variant (results are identical); ``skin`` (m)
    replaces the stored Verlet skin, and the neighbour list is rebuilt with it at
    once (a list of the old skin could miss pairs the new one waits for).
    """
    from ..engine import ContactLaw, Particles, Scene, Simulation
    from ..engine.effects import effect_from_dict
    from ..engine.walls import wall_from_spec
    from ..geometry import ShapeTable

    meta, arrays = read_checkpoint(path)
    # The table is restored as stored: re-deriving it would shift the
    # centroids by rounding and break the bitwise continuation.
    shapes = ShapeTable(**{k[7:]: v for k, v in arrays.items() if k.startswith("shapes.")})
    particles = Particles(shapes, arrays["shape_index"], arrays["pos"], arrays["ang"],
                          arrays["vel"], arrays["spin"], arrays["density"])
    # the walls where they are now, so that the first evaluation sees the true contacts
    walls = [wall_from_spec(spec).moved_to(point)
             for spec, point in zip(meta["walls"], arrays["wall_point"])]
    scene = Scene(particles, ContactLaw(meta["kn"]), walls,
                  [effect_from_dict(e) for e in meta["effects"]])
    # the stored step may have been set unvalidated (set_time_step(validate=False)):
    # build with the default step, and restore() puts the stored one back
    settings = dict(meta["settings"])
    if skin is not None:
        settings["skin"] = skin
    sim = Simulation(scene, parallel=parallel, **settings)
    sim.restore(arrays, meta)
    if skin is not None and skin != meta["settings"]["skin"]:
        sim.neighbours.rebuild(sim.state.positions)
    if dt is not None:
        sim.set_time_step(dt)
    return sim


# --------------------------------------------------------------------------- run checkpoints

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


# --------------------------------------------------------------------------- stage checkpoints

class StageCheckpoint:
    """A preparation stage's progress (a pluviation, a consolidation) in a folder of its own.

    The stage writes its simulation every ``every`` seconds of wall time at a
    boundary of its loop, and once more when it ends (``done``); a stage killed
    in between resumes from the newest complete checkpoint and, since a
    checkpoint continues bit for bit, ends with exactly the numbers of an
    unbroken stage. The folder is written by :func:`write_checkpoint` (the
    previous checkpoint is kept until the new one has been read back).

    Parameters
    ----------
    folder : path of the stage's folder (created on the first save)
    key : what the stage was started from (a digest of its input and arguments);
        a folder written for another key is refused rather than resumed
    every : seconds of wall time between checkpoints, >= 0 (0: at every boundary)
    """

    def __init__(self, folder, key: str, every: float = 300.0):
        self.every = check_range("every", every, 0.0)
        self.folder, self.key = Path(folder), str(key)
        self._last = time.monotonic()

    def resume(self):
        """(simulation, record) of the newest usable checkpoint, or (None, None) if there is none.

        Raises ValueError when the folder's checkpoints were made for another key.
        """
        from ..engine import Simulation

        usable = [c for c in checkpoints(self.folder) if c[1] is not None]
        if not usable:
            return None, None
        path, record, _ = usable[0]
        if record.get("key") != self.key:
            raise ValueError(f"{self.folder}: holds the progress of another stage (key "
                             f"{record.get('key')!r}, expected {self.key!r}); delete the folder "
                             f"to start this stage afresh")
        return Simulation.from_checkpoint(path), record

    def save(self, sim, done: bool = False, **record):
        """Checkpoint ``sim`` if ``every`` seconds have passed since the last one or since this
        object was made (always when ``done``).

        ``record`` (JSON-serialisable) is stored with it and returned by :meth:`resume`.
        """
        now = time.monotonic()
        if not done and now - self._last < self.every:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        write_checkpoint(sim.save_checkpoint, self.folder,
                         dict(record, key=self.key, frame=int(sim.step), done=bool(done)))
        self._last = time.monotonic()
