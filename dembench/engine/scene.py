"""What a scene is made of: particles, walls, the contact law and the effects it names.

Every constructor validates its input and raises ``ValueError`` naming the
parameter and its allowed range, so that nothing runs on a bad value.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry import ShapeTable


def _positive(name, value):
    value = float(value)
    if not np.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} = {value!r}: must be finite and > 0")
    return value


def _non_negative(name, value):
    value = float(value)
    if not np.isfinite(value) or value < 0.0:
        raise ValueError(f"{name} = {value!r}: must be finite and >= 0")
    return value


def _vector(name, value):
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.shape != (2,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} = {value!r}: must be two finite numbers")
    return v


# --------------------------------------------------------------------------- particles

class Particles:
    """Convex polygon particles as a structure of arrays.

    Parameters
    ----------
    shapes : ShapeTable
    shape_index : (N,) int, row of ``shapes`` for each particle
    positions : (N, 2) centroids, m
    angles : (N,) rad, optional (0)
    velocities : (N, 2) m/s, optional (0)
    spins : (N,) rad/s, optional (0)
    density : float or (N,), kg/m^3; mass per unit thickness is density * area
    """

    def __init__(self, shapes: ShapeTable, shape_index, positions, angles=None, velocities=None,
                 spins=None, density=2650.0):
        self.shapes = shapes
        shape_index = np.asarray(shape_index, dtype=np.int64).reshape(-1)
        n = shape_index.shape[0]
        if n < 1:
            raise ValueError("shape_index: at least one particle is required")
        if shape_index.min() < 0 or shape_index.max() >= shapes.n_shapes:
            raise ValueError(f"shape_index: values must be in 0..{shapes.n_shapes - 1}")
        self.shape_index = shape_index
        self.positions = self._array("positions", positions, (n, 2))
        self.angles = self._array("angles", np.zeros(n) if angles is None else angles, (n,))
        self.velocities = self._array(
            "velocities", np.zeros((n, 2)) if velocities is None else velocities, (n, 2))
        self.spins = self._array("spins", np.zeros(n) if spins is None else spins, (n,))
        density = np.broadcast_to(np.asarray(density, dtype=np.float64), (n,)).copy()
        if not np.all(np.isfinite(density)) or np.any(density <= 0.0):
            raise ValueError(f"density: must be finite and > 0 kg/m^3 (min given {density.min()})")
        self.density = density

    @staticmethod
    def _array(name, value, shape):
        a = np.array(value, dtype=np.float64)
        if a.shape != shape:
            raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{name}: values must be finite")
        return a

    @property
    def n(self) -> int:
        return int(self.shape_index.shape[0])

    @property
    def area(self) -> np.ndarray:
        """(N,) m^2"""
        return self.shapes.area[self.shape_index]

    @property
    def mass(self) -> np.ndarray:
        """(N,) kg/m"""
        return self.density * self.area

    @property
    def inertia(self) -> np.ndarray:
        """(N,) kg m^2/m about the centroid"""
        return self.density * self.shapes.polar_moment[self.shape_index]


# --------------------------------------------------------------------------- walls

@dataclass
class LineWall:
    """An infinite rigid line; its solid is the half-plane behind ``normal``.

    Parameters
    ----------
    point : (2,) a point on the line, m
    normal : (2,) direction pointing into the domain (normalised here)
    friction : particle-wall friction coefficient; None uses the particles'
    name : label used in outputs and by wall effects
    """

    point: tuple
    normal: tuple
    friction: float | None = None
    name: str = ""

    def __post_init__(self):
        self.point = _vector("LineWall.point", self.point)
        n = _vector("LineWall.normal", self.normal)
        length = float(np.hypot(*n))
        if length == 0.0:
            raise ValueError("LineWall.normal: must be a non-zero vector")
        self.normal = n / length
        if self.friction is not None:
            self.friction = _non_negative("LineWall.friction", self.friction)


@dataclass
class SegmentWall:
    """A finite rigid segment, the face of a convex box of ``thickness`` behind it.

    The domain is on the left of the direction start -> end; the box extends
    ``thickness`` to the right. Particles touching the ends meet the box's
    corners, which keeps the contact law energy-conserving there too.
    """

    start: tuple
    end: tuple
    thickness: float
    friction: float | None = None
    name: str = ""

    def __post_init__(self):
        self.start = _vector("SegmentWall.start", self.start)
        self.end = _vector("SegmentWall.end", self.end)
        if np.hypot(*(self.end - self.start)) == 0.0:
            raise ValueError("SegmentWall: start and end must differ")
        self.thickness = _positive("SegmentWall.thickness", self.thickness)
        if self.friction is not None:
            self.friction = _non_negative("SegmentWall.friction", self.friction)

    @property
    def normal(self) -> np.ndarray:
        d = self.end - self.start
        d = d / np.hypot(*d)
        return np.array([-d[1], d[0]])

    def box(self) -> np.ndarray:
        """(4, 2) counter-clockwise box vertices, m."""
        back = -self.normal * self.thickness
        return np.array([self.start + back, self.end + back, self.end, self.start])


# --------------------------------------------------------------------------- contact law

@dataclass(frozen=True)
class ContactLaw:
    """Energy-conserving normal law U = c S^2 / 2 on the overlap area S.

    With c = k_n / L^2, L the mean equivalent diameter of the pair (a wall
    contact uses the particle's), the normal force is F = c S |AB|. Two flat
    faces of length l in contact at depth d give F = k_n (l / L)^2 d; a vertex
    of interior angle a pressing a face to depth d gives
    F = 2 k_n tan^2(a/2) d^3 / L^2. Both rise continuously from zero. See
    docs/contact-law.md for the overlaps at a working stress.

    Parameters
    ----------
    normal_stiffness : k_n, Pa (N/m per m of depth, per unit thickness), > 0
    """

    normal_stiffness: float

    def __post_init__(self):
        _positive("ContactLaw.normal_stiffness", self.normal_stiffness)


# --------------------------------------------------------------------------- effects

class Effect:
    """Base of the operations a scene can name; each adds one term to the step."""


@dataclass(frozen=True)
class Gravity(Effect):
    """Uniform body force m g on the true (unscaled) mass; ``acceleration`` in m/s^2."""

    acceleration: tuple = (0.0, -9.81)

    def __post_init__(self):
        object.__setattr__(self, "acceleration", tuple(_vector("Gravity.acceleration",
                                                               self.acceleration)))


@dataclass(frozen=True)
class ContactFriction(Effect):
    """Tangential spring-slider at the chord midpoint with Coulomb limit mu * F_n.

    Parameters
    ----------
    coefficient : mu between particles, >= 0
    stiffness_ratio : k_t / k_n, in (0, 1]
    wall_coefficient : mu between particles and walls whose own friction is None;
        None means the particles' mu
    """

    coefficient: float
    stiffness_ratio: float = 0.5
    wall_coefficient: float | None = None

    def __post_init__(self):
        _non_negative("ContactFriction.coefficient", self.coefficient)
        r = float(self.stiffness_ratio)
        if not (0.0 < r <= 1.0):
            raise ValueError(f"ContactFriction.stiffness_ratio = {r!r}: allowed range (0, 1]")
        if self.wall_coefficient is not None:
            _non_negative("ContactFriction.wall_coefficient", self.wall_coefficient)


@dataclass(frozen=True)
class ContactDamping(Effect):
    """Viscous contact damping set from a coefficient of restitution e in (0, 1].

    The damping ratio is zeta = -ln e / sqrt(pi^2 + ln^2 e); the normal dashpot
    is 2 zeta sqrt(m_eff c) |AB|, i.e. 2 zeta sqrt(m_eff k) with k = c |AB|^2 the
    stiffness of the contact's current chord, which makes e exact for face-face
    contacts (a linear spring). The tangential dashpot is 2 zeta sqrt(m_eff k_t).
    """

    restitution: float

    def __post_init__(self):
        e = float(self.restitution)
        if not (0.0 < e <= 1.0):
            raise ValueError(f"ContactDamping.restitution = {e!r}: allowed range (0, 1]")

    @property
    def damping_ratio(self) -> float:
        le = np.log(self.restitution)
        return float(-le / np.sqrt(np.pi ** 2 + le ** 2))


@dataclass(frozen=True)
class LocalDamping(Effect):
    """Cundall's local (non-viscous) damping, coefficient in [0, 1)."""

    coefficient: float = 0.7

    def __post_init__(self):
        a = float(self.coefficient)
        if not (0.0 <= a < 1.0):
            raise ValueError(f"LocalDamping.coefficient = {a!r}: allowed range [0, 1)")


@dataclass(frozen=True)
class WallVelocity(Effect):
    """Drive wall ``wall`` (index or name) at a constant velocity (2,), m/s."""

    wall: int | str
    velocity: tuple

    def __post_init__(self):
        object.__setattr__(self, "velocity", tuple(_vector("WallVelocity.velocity",
                                                           self.velocity)))


@dataclass(frozen=True)
class WallServo(Effect):
    """Move wall ``wall`` along its normal so that it carries ``target_force``.

    The wall's speed into the domain is gain * (target - F), clipped to
    +-max_speed, with F the compressive normal force the wall receives (N/m).
    """

    wall: int | str
    target_force: float
    gain: float
    max_speed: float

    def __post_init__(self):
        _non_negative("WallServo.target_force", self.target_force)
        _positive("WallServo.gain", self.gain)
        _positive("WallServo.max_speed", self.max_speed)


@dataclass(frozen=True)
class MembranePressure(Effect):
    """A flexible lateral boundary at constant pressure, between two platens.

    On each side the outermost particle vertex in every horizontal bin (bins of
    ``bin_size`` spanning the gap between the line walls ``bottom`` and ``top``)
    is found every ``update_every`` steps; the polyline through those vertices,
    closed to the platens, carries ``pressure`` (Pa) along its inward normal,
    applied every step as point loads at the vertices. The polyline follows the
    bulging specimen and, with the platens, outlines it (``membrane_outline``).

    Parameters
    ----------
    pressure : Pa, >= 0
    bottom, top : names or indices of horizontal line walls (normals +y and -y)
    bin_size : m; default half the mean equivalent diameter
    update_every : steps between chain updates, >= 1
    """

    pressure: float
    bottom: int | str = "bottom"
    top: int | str = "top"
    bin_size: float | None = None
    update_every: int = 10

    def __post_init__(self):
        _non_negative("MembranePressure.pressure", self.pressure)
        if self.bin_size is not None:
            _positive("MembranePressure.bin_size", self.bin_size)
        if int(self.update_every) < 1:
            raise ValueError(f"MembranePressure.update_every = {self.update_every!r}: must be >= 1")


EFFECT_TYPES = {cls.__name__: cls for cls in
                (Gravity, ContactFriction, ContactDamping, LocalDamping, WallVelocity, WallServo,
                 MembranePressure)}


def effect_to_dict(effect: Effect) -> dict:
    d = {k: (list(v) if isinstance(v, tuple) else v) for k, v in effect.__dict__.items()}
    return {"type": type(effect).__name__, **d}


def effect_from_dict(d: dict) -> Effect:
    d = dict(d)
    return EFFECT_TYPES[d.pop("type")](**d)


@dataclass
class Scene:
    """A simulation's ingredients; ``Simulation(scene)`` assembles the step from them."""

    particles: Particles
    contact: ContactLaw
    walls: list = field(default_factory=list)
    effects: list = field(default_factory=list)
