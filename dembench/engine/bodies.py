"""What does not change along a run: each particle's shape, mass and size, and its world geometry."""

from __future__ import annotations

import numpy as np


class Bodies:
    """Per-particle constants of a ``Particles`` set, and the world-frame polygons.

    Attributes
    ----------
    shapes : ShapeTable
    shape : (N,) int64 row of the shape table
    local_vertices : (S, V, 2) body-frame vertices, m, V the largest vertex count
    shape_nv : (S,) int64 vertex count of each shape
    area : (S,) shape areas, m^2
    mass, inertia : (N,) true mass (kg/m) and moment of inertia (kg m^2/m)
    inv_mass, inv_inertia : (N,) inverses of the density-scaled ones
    radius : (N,) circumradius, m;  size : (N,) equivalent diameter, m
    vertices, edge_normals : (N, V, 2) world vertices and outward edge normals
    edge_offsets : (N, V) edge-line offsets (kept current by the step kernels)
    """

    def __init__(self, particles, density_scaling: float = 1.0):
        shapes = particles.shapes
        self.shapes = shapes
        n = particles.n
        self.max_vertices = int(shapes.n_vertices.max())
        self.local_vertices = np.ascontiguousarray(shapes.local_vertices[:, : self.max_vertices])
        self.shape_nv = shapes.n_vertices.astype(np.int64)
        self.shape = particles.shape_index.copy()
        self.density = particles.density
        self.mass = particles.mass
        self.inertia = particles.inertia
        self.inv_mass = 1.0 / (self.mass * density_scaling)
        self.inv_inertia = 1.0 / (self.inertia * density_scaling)
        self.radius = shapes.circumradius[self.shape].copy()
        self.size = shapes.equivalent_diameter[self.shape].copy()
        self.area = shapes.area.copy()
        self.vertices = np.zeros((n, self.max_vertices, 2))
        self.edge_normals = np.zeros((n, self.max_vertices, 2))
        self.edge_offsets = np.zeros((n, self.max_vertices))

    @property
    def n(self) -> int:
        return int(self.shape.shape[0])

    def particle_area(self) -> np.ndarray:
        """(N,) area of each particle, m^2."""
        return self.area[self.shape]
