"""Specimens: pentagon assemblies made by pluviation, consolidated, trimmed, saved.

The paper's specimens (Fu & Dafalias 2011a) are pluviated dense assemblies of
elongated pentagons whose long axes lie preferentially along a bedding plane
tilted by delta, consolidated isotropically to sigma0 = 100 kPa (e = 0.173), and
trimmed: B (9000) and C (4500) are cut out of the centre of A (18000) with the
same height/width ratio 2.2.

Pluviation here rains particles with long axes at delta (+- a spread) towards a
bedding plane tilted by delta: gravity acts normal to the bedding plane, so an
elongated particle lands on its long side and keeps its orientation.
Consolidation switches gravity off and servo-controls the four container walls
to sigma0 with a lowered friction, which sets the density.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import __version__
from .checks import check_choice, check_range
from .engine import (ContactDamping, ContactFriction, ContactLaw, Gravity, LineWall, LocalDamping,
                     Particles, RotationRestraint, Scene, Simulation, WallServo)
from .geometry import ShapeTable, nearest_angle, pentagon_shape_table
from .io.checkpoint import StageCheckpoint
from .measure.global_measures import VOID_RATIO_DEFINITIONS
from .presets import DEPOSIT_NORMAL_STIFFNESS, MATERIAL
from .presets import FABRICATION as _F

WALL_NAMES = ("bottom", "right", "top", "left")


@dataclass
class Specimen:
    """A particle assembly in a rectangular box, at rest.

    Attributes
    ----------
    shapes : ShapeTable
    shape_index : (N,) int
    positions : (N, 2) m
    angles : (N,) rad
    density : (N,) kg/m^3
    box : (4,) xmin, ymin, xmax, ymax of the walls that hold it, m
    attrs : provenance and state (delta, spread, seed, sigma0, friction, void ratio...)
    """

    shapes: ShapeTable
    shape_index: np.ndarray
    positions: np.ndarray
    angles: np.ndarray
    density: np.ndarray
    box: np.ndarray
    attrs: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.shape_index.shape[0])

    @property
    def solid_area(self) -> float:
        """m^2 (overlaps are not subtracted; they are small at the working stress)."""
        return float(np.sum(self.shapes.area[self.shape_index]))

    @property
    def box_area(self) -> float:
        x0, y0, x1, y1 = self.box
        return float((x1 - x0) * (y1 - y0))

    @property
    def void_ratio(self) -> float:
        """(box area - solid area) / solid area."""
        return self.box_area / self.solid_area - 1.0

    @property
    def mean_size(self) -> float:
        """Mean equivalent diameter, m."""
        return float(np.mean(self.shapes.equivalent_diameter[self.shape_index]))

    def particles(self) -> Particles:
        return Particles(self.shapes, self.shape_index, self.positions, self.angles,
                         density=self.density)

    def walls(self, friction: float | None = None) -> list:
        x0, y0, x1, y1 = self.box
        return [LineWall((0.0, y0), (0.0, 1.0), friction, "bottom"),
                LineWall((x1, 0.0), (-1.0, 0.0), friction, "right"),
                LineWall((0.0, y1), (0.0, -1.0), friction, "top"),
                LineWall((x0, 0.0), (1.0, 0.0), friction, "left")]

    # ------------------------------------------------------------------ io

    def to_dataset(self):
        import xarray as xr

        s = self.shapes
        ds = xr.Dataset(
            dict(
                local_vertices=(("shape", "vertex", "xy"), s.local_vertices,
                                dict(units="m", long_name="body-frame vertices (centroidal)")),
                n_vertices=(("shape",), s.n_vertices, dict(units="1",
                                                           long_name="vertex count")),
                shape_area=(("shape",), s.area, dict(units="m2", long_name="shape area")),
                shape_polar_moment=(("shape",), s.polar_moment,
                                    dict(units="m4", long_name="polar second moment of area")),
                shape_circumradius=(("shape",), s.circumradius,
                                    dict(units="m", long_name="circumradius")),
                shape_equivalent_diameter=(("shape",), s.equivalent_diameter,
                                           dict(units="m", long_name="equivalent diameter")),
                shape_max_edge=(("shape",), s.max_edge, dict(units="m", long_name="longest edge")),
                shape_index=(("particle",), self.shape_index, dict(units="1",
                                                                   long_name="shape of particle")),
                position=(("particle", "xy"), self.positions,
                          dict(units="m", long_name="centroid position")),
                angle=(("particle",), self.angles, dict(units="rad", long_name="orientation")),
                density=(("particle",), self.density, dict(units="kg m-3", long_name="density")),
                box=(("side",), np.asarray(self.box, dtype=np.float64),
                     dict(units="m", long_name="xmin, ymin, xmax, ymax of the container")),
            ),
            attrs={**{k: v for k, v in self.attrs.items() if v is not None},
                   "dembench_version": __version__, "kind": "dembench specimen"},
        )
        return ds

    def save(self, path):
        """Write a netCDF file (temporary name, then rename)."""
        path = os.fspath(path)
        tmp = path + ".tmp"
        self.to_dataset().to_netcdf(tmp, engine="netcdf4")
        os.replace(tmp, path)

    @classmethod
    def load(cls, path) -> "Specimen":
        import xarray as xr

        with xr.open_dataset(os.fspath(path), engine="netcdf4") as ds:
            ds = ds.load()
        if ds.attrs.get("kind") != "dembench specimen":
            raise ValueError(f"{path}: not a dembench specimen file")
        shapes = ShapeTable(ds.local_vertices.values, ds.n_vertices.values.astype(np.int64),
                            ds.shape_area.values, ds.shape_polar_moment.values,
                            ds.shape_circumradius.values, ds.shape_equivalent_diameter.values,
                            ds.shape_max_edge.values)
        attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in ds.attrs.items()
                 if k not in ("dembench_version", "kind")}
        return cls(shapes, ds.shape_index.values.astype(np.int64), ds.position.values,
                   ds.angle.values, ds.density.values, ds.box.values, attrs)

    # ------------------------------------------------------------------ measures

    def orientation_fabric(self):
        """Bedding direction of the long axes: (angle in degrees mod 180, anisotropy in [0, 1])."""
        return orientation_of(self.shapes, self.shape_index, self.angles)


def orientation_of(shapes: ShapeTable, shape_index, angles):
    """Mean long-axis direction (deg, in [0, 180)) and the anisotropy of the long-axis fabric.

    The long axis of a shape is the principal axis of its largest second moment;
    the fabric tensor is the mean of n n^T over particles; its anisotropy is the
    difference of its eigenvalues over their sum.
    """
    axes = np.array([_long_axis_angle(shapes.polygon(k)) for k in range(shapes.n_shapes)])
    a = axes[shape_index] + np.asarray(angles)
    n = np.column_stack([np.cos(a), np.sin(a)])
    f = n.T @ n / len(a)
    w, v = np.linalg.eigh(f)
    major = v[:, 1]
    return float(np.degrees(np.arctan2(major[1], major[0])) % 180.0), float((w[1] - w[0]) / w.sum())


def _long_axis_angle(poly):
    """Angle (rad) of the body-frame axis along which the shape is longest (least inertia)."""
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    ixx = np.sum(c * (y * y + y * yn + yn * yn)) / 12.0    # integral y^2
    iyy = np.sum(c * (x * x + x * xn + xn * xn)) / 12.0    # integral x^2
    ixy = np.sum(c * (x * yn + 2 * x * y + 2 * xn * yn + xn * y)) / 24.0
    # second-moment tensor of positions: [[iyy, ixy], [ixy, ixx]]; long axis = major eigvec
    m = np.array([[iyy, ixy], [ixy, ixx]])
    w, v = np.linalg.eigh(m)
    return float(np.arctan2(v[1, 1], v[0, 1]))


# --------------------------------------------------------------------------- fabrication

def _stage(folder, every, what: str, arrays=(), **params) -> StageCheckpoint | None:
    """The checkpoint of a preparation stage in ``folder``, keyed by its input (None: no folder)."""
    if folder is None:
        return None
    digest = hashlib.sha256(json.dumps([what, params], sort_keys=True, default=repr).encode())
    for a in arrays:
        digest.update(np.ascontiguousarray(a).tobytes())
    return StageCheckpoint(folder, digest.hexdigest(), every)


def _specimen_arrays(specimen: "Specimen"):
    return (specimen.positions, specimen.angles, specimen.shape_index, specimen.density,
            specimen.box, specimen.shapes.local_vertices)


RAIN_DEFAULTS = dict(width=None, height_to_width=_F.height_to_width, spread=_F.spread,
                     mean_size=_F.mean_size, size_range=_F.size_range,
                     aspect_ratio=_F.aspect_ratio, density=MATERIAL.density,
                     normal_stiffness=DEPOSIT_NORMAL_STIFFNESS, friction=0.5, gravity=500.0,
                     restitution=0.2, seed=0)
"""The rain's settings (``pluviate``'s defaults), shared with :func:`fall_steps`."""


def _rain(n_particles, width, height_to_width, spread, mean_size, size_range, aspect_ratio,
          density, normal_stiffness, friction, gravity, restitution, seed):
    """The pluviation at its start: (simulation, particles, width, fall height in m)."""
    n_particles = check_range("n_particles", n_particles, 10, integer=True)
    check_range("height_to_width", height_to_width, 0.0, low_open=True)
    check_range("spread", spread, 0.0)
    check_range("mean_size", mean_size, 0.0, low_open=True)
    check_range("density", density, 0.0, low_open=True)
    check_range("normal_stiffness", normal_stiffness, 0.0, low_open=True)
    check_range("friction", friction, 0.0)
    check_range("gravity", gravity, 0.0, low_open=True)
    rng = np.random.default_rng(seed)
    shapes = pentagon_shape_table(64, mean_size, size_range, aspect_ratio, rng)
    shape_index = rng.integers(0, shapes.n_shapes, n_particles)
    area = float(np.sum(shapes.area[shape_index]))
    if width is None:
        width = np.sqrt(area / 0.82 / height_to_width)
    width = check_range("width", width, 0.0, low_open=True)
    rmax = float(shapes.circumradius.max())
    pitch = 2.05 * rmax
    per_row = max(1, int(width / pitch))
    rows = int(np.ceil(n_particles / per_row))
    k = np.arange(n_particles)
    r, c = k // per_row, k % per_row
    slack = width / per_row - 2.0 * rmax
    x = (c + 0.5) * (width / per_row) + rng.uniform(-0.45, 0.45, n_particles) * max(slack, 0.0)
    y = (r + 0.5) * pitch
    angles = np.radians(spread) * rng.standard_normal(n_particles)
    particles = Particles(shapes, shape_index, np.column_stack([x, y]), angles, density=density)
    height = (rows + 0.5) * pitch
    box = np.array([0.0, 0.0, width, height])
    walls = Specimen(shapes, shape_index, particles.positions, angles, particles.density,
                     box).walls()
    walls = [w for w in walls if w.name != "top"]
    sim = Simulation(Scene(particles, ContactLaw(normal_stiffness), walls,
                           [Gravity((0.0, -gravity)), ContactFriction(friction),
                            ContactDamping(restitution)]),
                     domain=(-width, -height, 2 * width, 2 * height))
    # the top row falls from the lattice's top onto a bed of solid fraction ~0.82
    fall = max(height - area / 0.82 / width, 0.0)
    return sim, particles, width, fall


def _fall_steps(sim, fall, gravity) -> int:
    return int(np.ceil(np.sqrt(2.0 * fall / gravity) / sim.dt))


def fall_steps(n_particles: int, **rain) -> int:
    """Steps the top row of :func:`pluviate`'s lattice takes to fall onto the bed, free fall.

    Deposits settled in 1.0-1.4 times this (625-2320 pentagons, 2026-12-21), so it sets
    ``pluviate``'s default ``max_steps`` and the experiments' predicted deposition time.
    The lattice is as tall as the specimen times ~3.7, so the steps grow as sqrt(N):
    ~190,000 for 625 pentagons, ~540,000 for 20,720 at the default settings.

    Parameters
    ----------
    n_particles : >= 10
    **rain : :func:`pluviate`'s shape, material and rain arguments (RAIN_DEFAULTS)
    """
    unknown = set(rain) - set(RAIN_DEFAULTS)
    if unknown:
        raise TypeError(f"fall_steps: unknown arguments {sorted(unknown)}; allowed "
                        f"{sorted(RAIN_DEFAULTS)}")
    args = dict(RAIN_DEFAULTS, **rain)
    sim, _, _, fall = _rain(n_particles, **args)
    return _fall_steps(sim, fall, args["gravity"])


def pluviate(n_particles: int, width: float | None = None,
             height_to_width: float = _F.height_to_width, spread: float = _F.spread,
             mean_size: float = _F.mean_size, size_range=_F.size_range,
             aspect_ratio: float = _F.aspect_ratio, density: float = 2650.0,
             normal_stiffness: float = 1e9, friction: float = 0.5, gravity: float = 500.0,
             restitution: float = 0.2, seed: int = 0, max_steps: int | None = None,
             settle_tolerance: float = 1e-4, progress: bool | None = None,
             checkpoint_dir=None, checkpoint_every: float = 300.0) -> Specimen:
    """Rain pentagons into a container, layer by layer, with horizontal bedding.

    Particles start on a loose lattice, one row per layer, long axes at 0 deg
    with a normal spread, and fall under gravity onto those already deposited.

    Parameters
    ----------
    n_particles : >= 10
    width : container width, m; default from ``height_to_width`` for a packing
        of solid fraction ~0.82
    spread : standard deviation of the long-axis angles, degrees, >= 0
    mean_size, size_range, aspect_ratio : particle shapes (see pentagon_shape_table)
    density : kg/m^3; normal_stiffness : Pa; friction : during deposition
    gravity : m/s^2 of the (scaled) deposition gravity; only the deposited fabric
        is kept, so its magnitude only sets how quickly particles rain
    restitution : contact damping while raining
    seed : shapes, positions and orientations are drawn from it
    max_steps : the rain stops here if it has not settled (attribute
        ``deposit_settled = 0``, and a warning); default the larger of 400,000 and
        3 x :func:`fall_steps`
    checkpoint_dir : folder that keeps the deposition's progress, written every
        ``checkpoint_every`` seconds of wall time; called again with the same
        arguments after a kill, pluviate resumes there and returns exactly what an
        unbroken call returns. None: no checkpoints. Delete the folder afterwards.
        ``max_steps`` may differ between the calls: a rain stopped unsettled goes on
        to the new one.

    Returns
    -------
    Specimen settled (kinetic energy < settle_tolerance of the gravitational
    energy released) in a box whose top is the highest particle.
    """
    sim, particles, width, fall = _rain(n_particles, width, height_to_width, spread, mean_size,
                                        size_range, aspect_ratio, density, normal_stiffness,
                                        friction, gravity, restitution, seed)
    n_particles = int(n_particles)
    if max_steps is None:
        max_steps = max(400_000, 3 * _fall_steps(sim, fall, gravity))
    max_steps = check_range("max_steps", max_steps, 1, integer=True)
    # max_steps is left out: it only says where an unsettled rain stops
    stage = _stage(checkpoint_dir, checkpoint_every, "pluviate", n_particles=n_particles,
                   width=width, height_to_width=height_to_width, spread=spread,
                   mean_size=mean_size, size_range=list(size_range), aspect_ratio=aspect_ratio,
                   density=density, normal_stiffness=normal_stiffness, friction=friction,
                   gravity=gravity, restitution=restitution, seed=seed,
                   settle_tolerance=settle_tolerance)
    record = None
    if stage is not None:
        resumed, record = stage.resume()
        sim = sim if resumed is None else resumed
    if record is None:
        record = dict(released=sim.energy()["gravitational"], settled=False)
    eg0, settled = record["released"], record["settled"]
    while not settled and sim.step < max_steps:
        sim.run(2000, progress=progress)
        e = sim.energy()
        settled = bool(e["kinetic"] < settle_tolerance * max(eg0 - e["gravitational"], 1e-300)
                       and sim.step > 4000)
        if stage is not None:
            stage.save(sim, released=eg0, settled=settled)
    if stage is not None:
        stage.save(sim, done=True, released=eg0, settled=settled)
    if not settled:
        e = sim.energy()
        warnings.warn(f"pluviate: not settled after max_steps = {max_steps} steps (kinetic "
                      f"energy {e['kinetic'] / max(eg0 - e['gravitational'], 1e-300):.3g} of the "
                      f"released, settle_tolerance {settle_tolerance:g}); the deposit has "
                      f"particles in flight (attribute deposit_settled = 0): raise max_steps",
                      stacklevel=2)
    top = float(np.max(sim.state.positions[:, 1] + sim.bodies.radius))
    attrs = dict(spread=float(spread), seed=int(seed), aspect_ratio=float(aspect_ratio),
                 size_min=float(size_range[0]), size_max=float(size_range[1]),
                 mean_size=float(mean_size), deposition_friction=float(friction),
                 deposition_gravity=float(gravity), normal_stiffness=float(normal_stiffness),
                 stage="pluviated", deposition_steps=int(sim.step),
                 deposit_settled=int(settled),
                 delta=0.0)
    return Specimen(particles.shapes, particles.shape_index, sim.state.positions.copy(),
                    sim.state.angles.copy(), particles.density,
                    np.array([0.0, 0.0, width, top]), attrs)


def rotate(specimen: Specimen, delta: float) -> Specimen:
    """The assembly turned by ``delta`` degrees about its box centre (box left undefined).

    Turning a horizontally bedded deposit tilts its bedding plane, and every
    particle's long axis with it, by delta: the fabric stays the same in every
    other respect, as in the paper's Example II.
    """
    d = np.radians(check_range("delta", delta))
    x0, y0, x1, y1 = specimen.box
    c = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)])
    rot = np.array([[np.cos(d), -np.sin(d)], [np.sin(d), np.cos(d)]])
    pos = (specimen.positions - c) @ rot.T + c
    attrs = dict(specimen.attrs, delta=float(delta % 180.0), stage="rotated")
    return Specimen(specimen.shapes, specimen.shape_index, pos, specimen.angles + d,
                    specimen.density, np.full(4, np.nan), attrs)


def trim(specimen: Specimen, n_particles: int, height_to_width: float = _F.height_to_width,
         center=None) -> Specimen:
    """Cut the ``n_particles`` particles nearest to ``center`` in a box of the given aspect.

    Particles are ranked by max(|dx| / W, |dy| / H) about the centre (default:
    the centroid of all particles), so the kept set is exactly the content of a
    rectangle of aspect height_to_width = H / W. The new box has that aspect and
    is widened by the largest circumradius, so that no particle crosses it.
    Re-equilibrate it with ``consolidate``.
    """
    n_particles = check_range("n_particles", n_particles, 10, specimen.n, integer=True)
    check_range("height_to_width", height_to_width, 0.0, low_open=True)
    c = specimen.positions.mean(axis=0) if center is None else np.asarray(center, float)
    d = specimen.positions - c
    rank = np.maximum(np.abs(d[:, 0]), np.abs(d[:, 1]) / height_to_width)
    keep = np.sort(np.argsort(rank, kind="stable")[:n_particles])
    half_w = rank[keep].max()
    a = half_w + float(specimen.shapes.circumradius.max())
    lo = c - np.array([a, height_to_width * a])
    hi = c + np.array([a, height_to_width * a])
    attrs = dict(specimen.attrs, stage="trimmed", trimmed_from=int(specimen.n),
                 trim_half_width=float(half_w), height_to_width=float(height_to_width))
    return Specimen(specimen.shapes, specimen.shape_index[keep], specimen.positions[keep].copy(),
                    specimen.angles[keep].copy(), specimen.density[keep],
                    np.array([lo[0], lo[1], hi[0], hi[1]]), attrs)


def trim_at_bedding(deposit: Specimen, delta: float, n_particles: int,
                    height_to_width: float = _F.height_to_width, max_correction: float = 10.0,
                    resolution: float = 0.25, tolerance: float = 0.25, offset: float = 0.0,
                    source_delta: float = 0.0) -> Specimen:
    """Turn the deposit so that the trimmed specimen's long axes point at ``delta``; trim it.

    ``trim(rotate(deposit, delta), ...)`` cuts a sample of the deposit whose mean
    long-axis direction is off delta by the deposit's local variation of its
    bedding: a few degrees at a few hundred pentagons (-8.8 to +2.6 deg in the reduced
    bedding sweep's 200-pentagon specimens, 2026-12-22). The paper characterises a
    specimen's delta by its predominant particle orientation, so this turns the
    deposit by delta + c instead, trying every c in [-max_correction,
    max_correction] in steps of ``resolution`` (deg), and keeps the c nearest 0
    among those whose specimen points within ``tolerance`` (deg) of delta, or the
    nearest direction if none does. The result is deterministic. (The fixed
    point c <- c - deviation oscillates: the trimmed set changes with the turn.)
    ``offset`` moves the cut across its width, for another specimen of the
    deposit at the same bedding. A source already bedded at delta (the size
    effect's A, out of which B and C are cut) is turned by ``delta - source_delta
    + c``.

    Parameters
    ----------
    deposit : the bedded assembly to cut from
    delta : bedding angle, deg
    n_particles, height_to_width : as ``trim``
    max_correction : deg, >= 0
    resolution, tolerance : deg, > 0
    offset : m; the cut's centre is the turned deposit's centroid moved by this along the
        cut's width (the turned frame's x axis)
    source_delta : deg, the bedding angle ``deposit`` already carries in its frame (0 for a
        deposit); the cut must then fit inside it, which the caller's ``max_correction`` bounds

    Returns
    -------
    Specimen
        As ``trim``, with attributes ``delta`` (nominal) and ``bedding_correction``
        (c, deg); ``consolidate`` records its direction as ``before_delta``.
    """
    delta = check_range("delta", delta)
    check_range("max_correction", max_correction, 0.0)
    check_range("resolution", resolution, 0.0, low_open=True)
    check_range("tolerance", tolerance, 0.0, low_open=True)
    offset = check_range("offset", offset)
    source_delta = check_range("source_delta", source_delta)
    steps = int(np.floor(max_correction / resolution + 1e-9))     # never beyond max_correction
    # nearest 0 first, so that the first within tolerance is the one kept
    corrections = sorted((resolution * k for k in range(-steps, steps + 1)), key=lambda c: (abs(c), c))
    best = None
    for c in corrections:
        turned = rotate(deposit, delta - source_delta + c)
        centre = turned.positions.mean(axis=0) + np.array([offset, 0.0])
        cut = trim(turned, n_particles, height_to_width, center=centre)
        direction = nearest_angle(cut.orientation_fabric()[0], delta)
        if best is None or abs(direction - delta) < abs(best[2] - delta):
            best = (cut, c, direction)
        if abs(direction - delta) <= tolerance:
            break
    cut, c, direction = best
    cut.attrs.update(delta=float(delta % 180.0), bedding_correction=float(c))
    if offset:
        cut.attrs["cut_offset"] = offset
    return cut


ROTATION_MODES = ("free", "restrained")
"""How ``consolidate`` lets the particles turn while the walls compact the specimen."""
RATTLER_MODES = ("excluded", "included")
"""Whether ``consolidate``'s kinetic stop criterion counts the rattlers."""

RELEASE_FRICTION = 0.5
"""``consolidate``'s default friction for the release of a restrained consolidation."""


def consolidate(specimen: Specimen, sigma0: float = 100e3,
                friction: float = _F.consolidation_friction,
                normal_stiffness: float | None = None, tolerance: float = 0.01,
                kinetic_tolerance: float = 1e-6, max_steps: int = 2_000_000,
                progress: bool | None = None, rotation: str = "free",
                restraint_stiffness: float = 0.01, release_friction: float = RELEASE_FRICTION,
                rattlers: str = "excluded", checkpoint_dir=None, checkpoint_every: float = 300.0,
                _spring_stage: dict | None = None) -> Specimen:
    """Isotropic compression to ``sigma0`` by four servo-controlled walls, gravity off.

    Each wall carries sigma0 times the current length of the specimen side it
    faces; local damping removes kinetic energy. The lowered ``friction`` sets
    the density reached (0 gives the densest state; the paper's dense e = 0.173
    needs a low value; the default, 0.03, is the shipped specimen's and the
    experiments', ``dembench.presets.FABRICATION``). Stops when all four wall stresses are within
    ``tolerance`` of sigma0 and the kinetic energy of the particles with two or more
    contacts (of all with ``rattlers="included"``) is below kinetic_tolerance of the
    elastic energy, or after ``max_steps`` (per stage).

    Parameters
    ----------
    rotation : {"free", "restrained"}
        ``"restrained"`` keeps the bedding: the compaction runs with a torsional
        spring on every particle (``RotationRestraint``, stiffness
        ``restraint_stiffness`` k_n d^2, d the mean size) tying it to its angle in
        ``specimen``; then the springs are released and the walls bring the
        specimen back to sigma0 at ``release_friction``, free to turn, so that it
        ends at rest without external torques.
    restraint_stiffness : > 0, in units of k_n d^2
    release_friction : >= 0
        Interparticle friction of the release. A high one keeps the fabric: at 200
        pentagons (benchmarks/specimen_fabric.py) 0.5 moved the direction by
        0.4-1.0 deg and the anisotropy by 3-5 %, the consolidation's 0.03 by 1.8-3.1 deg
        and 9-26 %.
    rattlers : {"excluded", "included"}
        Whether the kinetic energy the stop criterion counts includes the rattlers
        (particles with fewer than two contacts). Local damping acts against a
        particle's force, so a rattler coasts through its pore nearly undamped: at 200
        pentagons a few of them held the kinetic energy above 1e-6 of the elastic for
        150,000-250,000 steps after the loaded skeleton had come to rest (then within
        1e-4 of sigma0; docs/experiments.md, "Consolidation's stop criterion").
        ``"included"``: the criterion of the specimens made before 2026-12-23.
    checkpoint_dir, checkpoint_every : as in :func:`pluviate`: a consolidation called
        again after a kill resumes from its newest checkpoint, bit for bit

    Returns
    -------
    Specimen
        Its attributes hold the stage's stresses and steps, the long-axis fabric
        before (``before_delta``, ``before_anisotropy``) and after (``delta_measured``,
        ``anisotropy``), the particles' median absolute turn ``turn_median`` (deg),
        and for ``"restrained"`` the fabric after the spring stage (``restrained_*``).
    """
    sigma0 = check_range("sigma0", sigma0, 0.0, low_open=True)
    friction = check_range("friction", friction, 0.0)
    kn = specimen.attrs.get("normal_stiffness", 1e9) if normal_stiffness is None \
        else normal_stiffness
    kn = check_range("normal_stiffness", kn, 0.0, low_open=True)
    if rotation not in ROTATION_MODES:
        raise ValueError(f"rotation = {rotation!r}: allowed values {ROTATION_MODES}")
    restraint_stiffness = check_range("restraint_stiffness", restraint_stiffness, 0.0, low_open=True)
    release_friction = check_range("release_friction", release_friction, 0.0)
    if rattlers not in RATTLER_MODES:
        raise ValueError(f"rattlers = {rattlers!r}: allowed values {RATTLER_MODES}")
    before = specimen.orientation_fabric()
    run = dict(sigma0=sigma0, kn=kn, tolerance=tolerance, kinetic_tolerance=kinetic_tolerance,
               max_steps=max_steps, progress=progress)
    if rattlers != "included":
        # left out at its former value: checkpoints made before the option still resume
        run["rattlers"] = rattlers
    stage = _stage(checkpoint_dir, checkpoint_every, "consolidate", _specimen_arrays(specimen),
                   friction=friction, rotation=rotation, restraint_stiffness=restraint_stiffness,
                   release_friction=release_friction,
                   **{k: v for k, v in run.items() if k != "progress"})

    def sub(name):
        return None if stage is None else \
            StageCheckpoint(stage.folder / name, f"{stage.key}/{name}", stage.every)

    extra = {}
    if rotation == "restrained":
        # _spring_stage: consolidate_to_void_ratio's trials share the spring stage, which
        # only their release differs after (held specimen and its attributes, once made)
        spring_key = (id(specimen), friction, restraint_stiffness, repr(sorted(run.items())))
        if _spring_stage and _spring_stage["key"] != spring_key:
            raise ValueError("_spring_stage: made for another specimen or other settings")
        if _spring_stage is None or "held" not in _spring_stage:
            spring = RotationRestraint(restraint_stiffness * kn * specimen.mean_size ** 2)
            held, held_attrs = _servo_compress(specimen, friction=friction, effects=[spring],
                                               stage=sub("restrained"), **run)
            fab = held.orientation_fabric()
            spring_attrs = dict(restrained_delta=fab[0], restrained_anisotropy=fab[1],
                                restraint_stiffness=spring.stiffness,
                                restrained_steps=held_attrs["consolidation_steps"],
                                restrained_converged=held_attrs["converged"])
            if _spring_stage is not None:
                _spring_stage.update(key=spring_key, held=held, attrs=spring_attrs)
        else:
            held, spring_attrs = _spring_stage["held"], _spring_stage["attrs"]
        extra = dict(spring_attrs, release_friction=release_friction)
        out, attrs = _servo_compress(held, friction=release_friction, stage=sub("released"),
                                     **run)
        attrs["consolidation_steps"] += extra["restrained_steps"]
    else:
        out, attrs = _servo_compress(specimen, friction=friction, stage=stage, **run)
    delta, anisotropy = out.orientation_fabric()
    turn = np.degrees(np.abs(out.angles - specimen.angles))
    out.attrs = dict(specimen.attrs, stage="consolidated", sigma0=sigma0,
                     consolidation_friction=friction, normal_stiffness=kn, rotation=rotation,
                     rattlers=rattlers,
                     before_delta=before[0], before_anisotropy=before[1],
                     delta_measured=delta, anisotropy=anisotropy,
                     turn_median=float(np.median(turn)), **extra, **attrs)
    out.attrs["void_ratio"] = out.void_ratio
    return out


def _servo_compress(specimen: Specimen, sigma0, kn, friction, tolerance, kinetic_tolerance,
                    max_steps, progress, rattlers="included", effects=(),
                    stage: StageCheckpoint | None = None):
    """One servo stage of ``consolidate``: (the specimen at its end, the stage's attributes)."""
    sim, record = stage.resume() if stage is not None else (None, None)
    if sim is None:
        particles = specimen.particles()
        walls = specimen.walls(friction=0.0)
        probe = Simulation(Scene(particles, ContactLaw(kn), walls, []))
        max_speed = 1e-4 * specimen.mean_size / probe.dt
        x0, y0, x1, y1 = specimen.box
        lengths = {"bottom": x1 - x0, "top": x1 - x0, "left": y1 - y0, "right": y1 - y0}
        servos = [WallServo(name, sigma0 * lengths[name], max_speed / (sigma0 * lengths[name]),
                            max_speed) for name in WALL_NAMES]
        sim = Simulation(Scene(particles, ContactLaw(kn), walls,
                               [ContactFriction(friction), LocalDamping(0.7), *effects] + servos))
        record = dict(stresses={}, done=False)
    stresses, done = dict(record["stresses"]), record["done"]
    while not done and sim.step < max_steps:
        sim.run(1000, progress=progress)
        p = sim.walls.point
        w, h = p[1, 0] - p[3, 0], p[2, 1] - p[0, 1]
        for name in WALL_NAMES:
            length = w if name in ("bottom", "top") else h
            sim.set_servo_target(name, sigma0 * length)
            f = sim.wall_force(name)
            stresses[name] = float(abs(f @ sim.walls.normal[sim.walls.index(name)])) / length
        e = sim.energy()
        kinetic = e["kinetic"] if rattlers == "included" else \
            float(np.sum(sim.kinetic_energies()[sim.neighbours.contact_counts() >= 2]))
        done = bool(all(abs(v / sigma0 - 1.0) < tolerance for v in stresses.values())
                    and kinetic < kinetic_tolerance * e["elastic"])
        if stage is not None:
            stage.save(sim, stresses=stresses)
    if stage is not None and not record["done"]:
        stage.save(sim, done=True, stresses=stresses)
    p = sim.walls.point
    box = np.array([p[3, 0], p[0, 1], p[1, 0], p[2, 1]])
    attrs = dict(consolidation_steps=int(sim.step),
                 converged=int(all(abs(v / sigma0 - 1.0) < tolerance for v in stresses.values())),
                 **{f"stress_{k}": v for k, v in stresses.items()})
    out = Specimen(specimen.shapes, specimen.shape_index, sim.state.positions.copy(),
                   sim.state.angles.copy(), specimen.density, box, dict(specimen.attrs))
    return out, attrs


def initial_void_ratio(specimen: Specimen, definition: str = "outline") -> float:
    """The void ratio a biaxial test of ``specimen`` starts from: global.nc's first frame.

    ``definition`` "outline" is global.nc's ``void_ratio``: the area inside the
    membrane outline through the outermost vertices and between the platens,
    over the solid area inside it (``dembench.measure``). It counts the surface
    voids the outline spans, a layer whose share grows as the specimen shrinks
    (0.012-0.035 at 200 pentagons, 0.005-0.021 at 800 measured). "interior" is
    ``void_ratio_interior``: the same inside the outline shrunk by one mean
    equivalent diameter, without that layer. The box's void ratio
    (``Specimen.void_ratio``) counts the voids along the walls too and is larger.
    Builds the test without advancing it.
    """
    from .loading import BiaxialTest
    from .measure.global_measures import Reference, global_measures

    check_choice("definition", definition, VOID_RATIO_DEFINITIONS)
    # only the outline at step 0 is read: an inertial number valid at any sigma0 and size
    test = BiaxialTest(specimen, sigma3=float(specimen.attrs.get("sigma0", 100e3)),
                       inertial_number=1e-3,
                       normal_stiffness=float(specimen.attrs.get("normal_stiffness", 1e9)))
    frame, static = test.frame(), test.static()
    measures = global_measures(frame, static, Reference.from_frame(frame, static))
    return float(measures[VOID_RATIO_DEFINITIONS[definition]])


def consolidate_to_void_ratio(specimen: Specimen, target: float, sigma0: float = 100e3,
                              void_ratio_tolerance: float = 0.005,
                              friction: float = _F.consolidation_friction,
                              max_friction: float = 1.0, max_trials: int = 8,
                              out_of_reach: str = "raise", checkpoint_dir=None,
                              searched: str = "friction", slope: float | None = None,
                              definition: str = "outline", **consolidation) -> Specimen:
    """Consolidate at the interparticle friction that gives the initial void ratio ``target``.

    The friction while compacting sets the density (0: the densest state), so
    the friction is searched: a first consolidation at ``friction``, then
    bracketing (towards 0, or doubling up to ``max_friction``) and regula falsi
    (Illinois) on the friction until :func:`initial_void_ratio` is within
    ``void_ratio_tolerance`` of ``target``. Every trial starts from ``specimen``, so the
    result is deterministic. The void ratio is not strictly monotonic in the
    friction at a few hundred particles; the search keeps a bracket either way.

    Parameters
    ----------
    target : the void ratio wanted, > 0 (the paper: 0.173)
    void_ratio_tolerance : > 0, accepted |e0 - target|
    friction : the compaction's friction, and the search's first trial unless ``searched``
        says otherwise
    max_friction : the largest friction tried
    max_trials : consolidations at most, >= 1
    out_of_reach : "raise" (ValueError) or "nearest" (the trial nearest to ``target``, with
        ``void_ratio_reached = 0``) when ``target`` lies beyond what friction 0 or
        ``max_friction`` gives
    checkpoint_dir : folder whose subfolder ``trial_<k>`` keeps the k-th consolidation's
        progress (:func:`consolidate`); a search called again after a kill finds the
        finished trials at their last checkpoints and resumes the one it was in
    searched : ``"friction"`` (the compaction's, from ``friction`` on), or
        ``"release_friction"`` for a restrained consolidation (``rotation="restrained"``
        in ``consolidation``; ``friction`` is the spring stage's, and the search starts
        at consolidation's ``release_friction``, default 0.5): the springs keep the
        bedding but also the looseness, and the friction of the release, free to turn,
        sets e0 (at 200 pentagons from a deposit rained at friction 0: 0.153-0.167 at
        0.05, 0.172-0.178 at 0.2, 0.195-0.200 at 0.5)
    slope : None, or the expected d e0 / d friction (> 0) near ``target``. With it, the
        second trial goes where this slope puts the target from the first trial (the
        friction at least 0; up to ``max_friction``) instead of to friction 0 or to twice the
        first; then the search brackets and refines as without. At 200 pentagons a release
        at friction 0 took 172,000 steps against 37,000 at other frictions (the reduced
        sweep, 2026-12-23, where the first trial to the kept one measured 0.067-0.124, median
        0.090)
    definition : e0's definition, :func:`initial_void_ratio`'s: "outline" (global.nc's
        ``void_ratio``) or "interior" (``void_ratio_interior``, without the surface layer
        whose share depends on the specimen's size)
    **consolidation : further keyword arguments of :func:`consolidate`

    Returns
    -------
    Specimen
        The trial nearest to ``target``. Its attributes add ``target_void_ratio``,
        ``void_ratio_definition``, ``initial_void_ratio`` (e0 by :func:`initial_void_ratio`
        on ``definition``: the interior e0 for "interior", where the combined dataset's
        ``initial_void_ratio`` is always the outline's),
        ``void_ratio_reached`` (1 if within the tolerance), and the trials in order as
        comma-separated numbers: ``trial_frictions`` (of ``searched_friction``),
        ``trial_void_ratios``, ``trial_steps`` (each trial's consolidation, the spring stage
        included, which a release search runs once for all).

    Raises
    ------
    ValueError
        For arguments out of range, or (``out_of_reach="raise"``) when ``target`` lies
        below e0 at friction 0 (the densest this specimen gets by consolidation) or above
        e0 at ``max_friction`` by more than the tolerance: the message gives both.
    """
    target = check_range("target", target, 0.0, low_open=True)
    tolerance = check_range("void_ratio_tolerance", void_ratio_tolerance, 0.0, low_open=True)
    friction = check_range("friction", friction, 0.0)
    if searched not in ("friction", "release_friction"):
        raise ValueError(f"searched = {searched!r}: allowed 'friction' or 'release_friction'")
    check_choice("definition", definition, VOID_RATIO_DEFINITIONS)
    first = friction
    if searched == "release_friction":
        if consolidation.get("rotation") != "restrained":
            raise ValueError("searched = 'release_friction': only a restrained consolidation "
                             "has a release (give rotation='restrained')")
        first = check_range("release_friction",
                       consolidation.pop("release_friction", RELEASE_FRICTION), 0.0)
    max_friction = check_range("max_friction", max_friction, first, low_open=True)
    if slope is not None:
        slope = check_range("slope", slope, 0.0, low_open=True)
    max_trials = check_range("max_trials", max_trials, 1, integer=True)
    if out_of_reach not in ("raise", "nearest"):
        raise ValueError(f"out_of_reach = {out_of_reach!r}: allowed 'raise' or 'nearest'")
    trials = []
    # the trials of a release search differ after the spring stage only: it runs once
    shared = dict(_spring_stage={}) if searched == "release_friction" else {}

    def trial(f):
        folder = None if checkpoint_dir is None else \
            os.path.join(os.fspath(checkpoint_dir), f"trial_{len(trials)}")
        sp = consolidate(specimen, sigma0, checkpoint_dir=folder, **shared,
                         **{**consolidation, "friction": friction, searched: f})
        e = initial_void_ratio(sp, definition)
        trials.append((f, e, sp))
        return e - target

    def finish(reached):
        f, e, sp = min(trials, key=lambda t: abs(t[1] - target))
        # comma-separated: a specimen's attributes stay scalars (files, combine, run records)
        sp.attrs.update(target_void_ratio=target, initial_void_ratio=e,
                        void_ratio_definition=definition,
                        void_ratio_reached=int(reached), void_ratio_tolerance=tolerance,
                        searched_friction=searched,
                        trial_frictions=",".join(repr(float(t[0])) for t in trials),
                        trial_void_ratios=",".join(repr(float(t[1])) for t in trials),
                        trial_steps=",".join(str(int(t[2].attrs["consolidation_steps"]))
                                             for t in trials))
        return sp

    r = trial(first)
    if abs(r) <= tolerance:
        return finish(True)
    if r > 0:                            # too loose: towards the densest state
        hi, lo = (first, r), None
        guess = 0.0 if slope is None else max(first - r / slope, 0.0)
        if guess > 0.0 and len(trials) < max_trials:
            rg = trial(guess)
            if abs(rg) <= tolerance:
                return finish(True)
            if rg > 0:
                hi = (guess, rg)
            else:
                lo = (guess, rg)
        if lo is None:                   # not bracketed yet: friction 0 is the densest
            if hi[0] > 0.0 and len(trials) >= max_trials:
                return finish(False)
            r0 = hi[1] if hi[0] == 0.0 else trial(0.0)
            if abs(r0) <= tolerance:
                return finish(True)
            if r0 > 0:
                if out_of_reach == "nearest":
                    return finish(False)
                raise ValueError(f"target = {target:g}: below the densest state of this "
                                 f"specimen (e0 = {target + r0:.4f} at {searched} 0, tolerance "
                                 f"{tolerance:g}); lower the target or make a denser deposit")
            lo = (0.0, r0)
    else:                                # too dense: more friction, doubled until looser
        lo, f = (first, r), max(2.0 * first, 0.05) if slope is None else first - r / slope
        while True:
            if len(trials) >= max_trials:
                return finish(False)
            f = min(f, max_friction)
            rf = trial(f)
            if abs(rf) <= tolerance:
                return finish(True)
            if rf > 0:
                hi = (f, rf)
                break
            lo = (f, rf)
            if f >= max_friction:
                if out_of_reach == "nearest":
                    return finish(False)
                raise ValueError(f"target = {target:g}: above e0 = {target + rf:.4f} at "
                                 f"max_friction = {max_friction:g} ({searched}, tolerance "
                                 f"{tolerance:g}); "
                                 f"raise max_friction or lower the target")
            f *= 2.0
    side = 0                             # Illinois: halve the residual of an end kept twice
    while len(trials) < max_trials:
        (f0, r0), (f1, r1) = lo, hi
        f = f0 - r0 * (f1 - f0) / (r1 - r0)
        if not f0 < f < f1:
            f = 0.5 * (f0 + f1)
        rf = trial(f)
        if abs(rf) <= tolerance:
            return finish(True)
        if rf < 0:
            lo = (f, rf)
            if side == -1:
                hi = (hi[0], 0.5 * hi[1])
            side = -1
        else:
            hi = (f, rf)
            if side == 1:
                lo = (lo[0], 0.5 * lo[1])
            side = 1
    return finish(False)


def fabricate(n_particles: int, delta: float = _F.delta,
              height_to_width: float = _F.height_to_width, sigma0: float = 100e3,
              consolidation_friction: float = _F.consolidation_friction, seed: int = _F.seed,
              progress: bool | None = None, rotation: str = "free", rattlers: str = "excluded",
              **pluviation) -> Specimen:
    """Pluviate, turn the bedding to ``delta``, trim to n_particles and H/W, consolidate.

    The deposit is made large enough that a rectangle of the target aspect turned
    by delta fits inside its central part.
    """
    d = np.radians(delta % 180.0)
    # bounding box, in the deposit frame, of a W x H rectangle turned by delta
    c, s = abs(np.cos(d)), abs(np.sin(d))
    bw, bh = c + height_to_width * s, s + height_to_width * c
    factor = 1.15 * bw * bh / height_to_width
    n_dep = int(np.ceil(factor * n_particles)) + 20
    deposit = pluviate(n_dep, height_to_width=bh / bw, seed=seed, progress=progress,
                       **pluviation)
    turned = rotate(deposit, delta)
    cut = trim(turned, n_particles, height_to_width)
    return consolidate(cut, sigma0, consolidation_friction, progress=progress, rotation=rotation,
                       rattlers=rattlers)
