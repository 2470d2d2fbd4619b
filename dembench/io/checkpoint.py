"""Simulation checkpoints: one .npz file holding everything a run needs to continue bit for bit.

Layout (format 2): a JSON ``meta`` entry (format, dembench version, step, time,
dt, accumulated works, the walls' descriptions, the effects as dicts, the
Simulation settings, and each effect's scalars), the shape table
(``shapes.*``), ``shape_index`` and ``density``, the particle state (``pos``,
``ang``, ``vel``, ``spin``, ``force``, ``torque``, ...), the neighbour lists
with their tangential history (``_pairs``, ``_xi``, ...), the walls' arrays and
each effect's arrays (``Operation.state``). Files are written to a temporary
name, synced and renamed, so a crash leaves the previous checkpoint intact.
"""

from __future__ import annotations

import json
import os

import numpy as np

from .. import __version__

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


def load_checkpoint(path, dt: float | None = None, parallel: bool | None = None):
    """Rebuild the Simulation of a checkpoint; it continues exactly where it stopped.

    ``dt`` replaces the stored time step (e.g. to recover from an instability);
    ``parallel`` chooses the kernel variant (results are identical).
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
    sim = Simulation(scene, parallel=parallel, **meta["settings"])
    sim.restore(arrays, meta)
    if dt is not None:
        sim.set_time_step(dt)
    return sim
