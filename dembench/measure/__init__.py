"""Local measurement inside shear bands: the paper's techniques, automated.

Modules
-------
triangles   reference-triangle sets (Delaunay, chosen size) and the quality filter
kinematics  velocity gradient L, D, W, rates; least-squares gradient; finite differences
bands       painted grid, particle rotation, max-shear segments, automatic band detection
masks       particle-attached mask polygons
voids       raster and exact local void ratio, eq. (4) partition
fabric      coordination, contact / orientation fabric, Love-Weber stress, rotation statistics
local       LocalMeasures: everything above per frame inside masks
trajectory  Shapes of trajectory Datasets, make_trajectory (frames: dembench.frame.Frame)
synthetic   specimens and prescribed bands with known answers

See docs/local-measures.md for definitions, choices and measured accuracy.
"""

from ._common import MeasureError
from .bands import (BandDetector, inclination_estimates, max_shear_segments, otsu_threshold,
                    painted_grid, particle_rotation, rotation_history)
from .fabric import (contact_fabric, coordination_number, love_weber_stress, orientation_fabric,
                     rotation_statistics, shape_long_axes)
from .kinematics import (decompose, deformation_gradient, finite_difference_velocities,
                         least_squares_gradient, resolved_shear_rate, shear_strain_field,
                         slip_angle, triangles_to_particles, velocity_gradient)
from .local import LocalMeasures
from .masks import Mask, points_in_polygon
from .trajectory import Shapes, make_trajectory, shapes_from_dataset
from .triangles import (TriangleSet, delaunay_triangles, filter_triangles, sized_triangles,
                        triangle_geometry, triangles_in_polygon)
from .voids import exact_void_ratio, raster_void_ratio, void_partition

__all__ = [
    "MeasureError", "BandDetector", "inclination_estimates", "max_shear_segments", "otsu_threshold",
    "painted_grid", "particle_rotation", "rotation_history", "contact_fabric", "coordination_number",
    "love_weber_stress", "orientation_fabric", "rotation_statistics", "shape_long_axes", "decompose",
    "deformation_gradient", "finite_difference_velocities", "least_squares_gradient",
    "resolved_shear_rate", "shear_strain_field", "slip_angle", "triangles_to_particles",
    "velocity_gradient", "LocalMeasures", "Mask", "points_in_polygon", "Shapes",
    "make_trajectory", "shapes_from_dataset", "TriangleSet",
    "delaunay_triangles", "filter_triangles", "sized_triangles", "triangle_geometry",
    "triangles_in_polygon", "exact_void_ratio", "raster_void_ratio", "void_partition",
]
