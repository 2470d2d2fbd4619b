"""Rigid walls: their descriptions (``LineWall``, ``SegmentWall``) and their state in a run."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..checks import check_range, check_vector
from . import kernels as K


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
        self.point = check_vector("LineWall.point", self.point)
        n = check_vector("LineWall.normal", self.normal)
        length = float(np.hypot(*n))
        if length == 0.0:
            raise ValueError("LineWall.normal: must be a non-zero vector")
        self.normal = n / length
        if self.friction is not None:
            self.friction = check_range("LineWall.friction", self.friction, 0.0)

    def spec(self) -> dict:
        return dict(type="LineWall", point=self.point.tolist(), normal=self.normal.tolist(),
                    friction=self.friction, name=self.name)

    def moved_to(self, point) -> "LineWall":
        return LineWall(point, self.normal, self.friction, self.name)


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
        self.start = check_vector("SegmentWall.start", self.start)
        self.end = check_vector("SegmentWall.end", self.end)
        if np.hypot(*(self.end - self.start)) == 0.0:
            raise ValueError("SegmentWall: start and end must differ")
        self.thickness = check_range("SegmentWall.thickness", self.thickness, 0.0,
                                     low_open=True)
        if self.friction is not None:
            self.friction = check_range("SegmentWall.friction", self.friction, 0.0)

    @property
    def normal(self) -> np.ndarray:
        d = self.end - self.start
        d = d / np.hypot(*d)
        return np.array([-d[1], d[0]])

    def box(self) -> np.ndarray:
        """(4, 2) counter-clockwise box vertices, m."""
        back = -self.normal * self.thickness
        return np.array([self.start + back, self.end + back, self.end, self.start])

    def spec(self) -> dict:
        return dict(type="SegmentWall", start=self.start.tolist(), end=self.end.tolist(),
                    thickness=self.thickness, friction=self.friction, name=self.name)

    def moved_to(self, point) -> "SegmentWall":
        shift = np.asarray(point) - self.start
        return SegmentWall(point, self.end + shift, self.thickness, self.friction, self.name)


def wall_from_spec(spec: dict):
    spec = dict(spec)
    return {"LineWall": LineWall, "SegmentWall": SegmentWall}[spec.pop("type")](**spec)


class Walls:
    """The walls of a run as arrays (W rows), moved by the effects that drive them.

    Attributes
    ----------
    names : list of str
    kind : (W,) int64, ``kernels.LINE_WALL`` or ``kernels.POLYGON_WALL``
    normal, point : (W, 2) into-the-domain normal and reference point (m)
    velocity : (W, 2) m/s, the velocity of the next step
    displacement : (W, 2) m, accumulated since the start
    load : (W, 2) force the particles exert on each wall at the last evaluation, N/m
    vertices, plane_n, plane_o, center, radius, offset : derived geometry
    """

    def __init__(self, walls):
        self.walls = list(walls)
        nw = len(walls)
        self.names = [w.name or f"wall{k}" for k, w in enumerate(walls)]
        if len(set(self.names)) != nw:
            raise ValueError(f"walls: names must be unique, got {self.names}")
        self.kind = np.zeros(nw, dtype=np.int64)
        self.normal = np.zeros((nw, 2))
        self.point = np.zeros((nw, 2))
        self.velocity = np.zeros((nw, 2))
        self.vertices = np.zeros((nw, 4, 2))
        self.nv = np.zeros(nw, dtype=np.int64)
        self.plane_n = np.zeros((nw, 4, 2))
        self.plane_o = np.zeros((nw, 4))
        self.center = np.zeros((nw, 2))
        self.radius = np.zeros(nw)
        self.load = np.zeros((nw, 2))
        self.part_load = np.zeros((nw, 2))
        self.box0 = np.zeros((nw, 4, 2))
        self._driver = {}
        for k, w in enumerate(walls):
            if isinstance(w, LineWall):
                self.kind[k] = K.LINE_WALL
                self.normal[k] = w.normal
                self.point[k] = w.point
            elif isinstance(w, SegmentWall):
                self.kind[k] = K.POLYGON_WALL
                self.normal[k] = w.normal
                self.point[k] = w.start
                self.box0[k] = w.box() - w.start
                self.nv[k] = 4
            else:
                raise TypeError(f"walls[{k}]: expected LineWall or SegmentWall, got {type(w)}")
        self.displacement = np.zeros((nw, 2))
        self.offset = np.zeros(nw)
        self.update_geometry()

    def __len__(self) -> int:
        return len(self.walls)

    def update_geometry(self):
        for k in range(len(self.walls)):
            self.offset[k] = self.normal[k] @ self.point[k]
            if self.kind[k] == K.POLYGON_WALL:
                v = self.box0[k] + self.point[k]
                self.vertices[k] = v
                K.edge_planes(v, 4, self.plane_n[k], self.plane_o[k])
                self.center[k] = v.mean(axis=0)
                self.radius[k] = np.max(np.hypot(*(v - self.center[k]).T))

    def index(self, wall) -> int:
        """Row of ``wall`` (its name or index)."""
        if isinstance(wall, str):
            if wall not in self.names:
                raise ValueError(f"wall {wall!r}: no such wall; walls are {self.names}")
            return self.names.index(wall)
        wall = int(wall)
        if not 0 <= wall < len(self.walls):
            raise ValueError(f"wall = {wall}: allowed range 0..{len(self.walls) - 1}")
        return wall

    def claim(self, wall, effect) -> int:
        """Row of ``wall``, reserved for the one effect that drives it."""
        k = self.index(wall)
        if k in self._driver:
            raise ValueError(f"effects: wall {self.names[k]!r} is driven twice")
        self._driver[k] = effect
        return k

    def move(self, dt) -> np.ndarray:
        """Advance the moving walls by dt; returns which walls (W,) moved."""
        moving = np.any(self.velocity != 0.0, axis=1)
        if moving.any():
            self.point += dt * self.velocity
            self.displacement += dt * self.velocity
            self.update_geometry()
        return moving

    def force(self, wall) -> np.ndarray:
        """Force (2,) that the particles exert on ``wall`` (index or name), N/m."""
        return self.load[self.index(wall)].copy()

    def specs(self) -> list:
        """Descriptions of the walls where they are now (for checkpoints)."""
        return [w.spec() for w in self.walls]
