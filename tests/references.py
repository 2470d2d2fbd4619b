"""Shapely references for the tests' void ratios: exact polygon areas, independent of dembench.

Importable from every test module (pytest puts tests/, the folder of the top
conftest.py, on sys.path).
"""

import numpy as np
import shapely

from dembench.geometry import world_vertices


def particle_polygons(local_vertices, n_vertices, shape_index, positions, angles) -> list:
    """The particles as shapely Polygons at ``positions`` and ``angles`` (``world_vertices``)."""
    v = world_vertices(np.asarray(local_vertices, dtype=np.float64), n_vertices, shape_index,
                       np.asarray(positions, dtype=np.float64), np.asarray(angles, dtype=np.float64))
    nv = np.asarray(n_vertices)[shape_index]
    return [shapely.Polygon(v[i, :nv[i]]) for i in range(len(shape_index))]


def shapely_void_ratios(polygons, outline, mask_polys):
    """e of the specimen inside ``outline``, of the masks' union within it and of the remainder.

    The solid is the union of ``polygons`` (overlaps counted once).
    """
    solid = shapely.union_all(polygons)
    S = shapely.Polygon(outline)
    B = shapely.union_all([shapely.Polygon(p) for p in mask_polys]).intersection(S)

    def e(region):
        s = region.intersection(solid).area
        return (region.area - s) / s

    return e(S), e(B), e(S.difference(B))
