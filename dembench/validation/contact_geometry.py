"""Verification of the contact geometry: overlaps against shapely, forces against the potential.

The chord formulas give the overlap area's derivatives under a rigid motion of one
polygon; force and torque are -w'(S) times them, so agreement with central finite
differences of the area is the energy consistency of the contact law.
"""

from __future__ import annotations

import numpy as np

from ..engine.overlap import overlap, overlap_area_gradient
from .harness import Comparison
from .reference import area_gradient_fd, random_convex_polygon, shapely_overlap


def overlap_vs_shapely(quick=False):
    rng = np.random.default_rng(11)
    worst_a = worst_c = 0.0
    count = 0
    # the centroid error is relative to the polygons' size: a position's relative error
    for _ in range(300 if quick else 5000):
        p = random_convex_polygon(rng)
        q = random_convex_polygon(rng, scale=rng.uniform(0.3, 1.5),
                                  center=rng.uniform(-1.5, 1.5, 2))
        area, centroid, smaller = shapely_overlap(p, q)
        o = overlap(p, q)
        if area < 1e-4 * smaller:
            continue  # slivers: ill-conditioned for any method (see the tests)
        count += 1
        worst_a = max(worst_a, abs(o["area"] - area) / area)
        scale = max(np.ptp(p, axis=0).max(), np.ptp(q, axis=0).max())
        worst_c = max(worst_c, np.hypot(*(o["centroid"] - centroid)) / scale)
    return [Comparison(f"overlap area vs shapely ({count} random pairs): max rel. error",
                       worst_a, 0.0, worst_a, 1e-9),
            Comparison(f"overlap centroid vs shapely ({count} pairs): max error / polygon size",
                       worst_c, 0.0, worst_c, 1e-9)]


def area_derivatives(quick=False):
    """Chord formulas vs central finite differences of the overlap area."""
    rng = np.random.default_rng(12)
    worst = 0.0
    count = 0
    h = 1e-6
    for _ in range(200 if quick else 3000):
        p = random_convex_polygon(rng)
        q0 = random_convex_polygon(rng, scale=rng.uniform(0.3, 1.5))
        c = rng.uniform(-1.0, 1.0, 2)
        q = q0 + c
        o = overlap(p, q)
        if o["area"] < 1e-3 or o["n_cross"] == 0:
            continue
        grad, dth = overlap_area_gradient(p, q, c)
        fd = area_gradient_fd(p, q0, c, h)
        exact = np.array([grad[0], grad[1], dth])
        scale = np.linalg.norm(exact) + 1e-300
        worst = max(worst, float(np.max(np.abs(fd - exact))) / scale)
        count += 1
    return [Comparison(f"force and torque = -dU/dx, -dU/dtheta ({count} random pairs): max rel. "
                       "error vs finite differences", worst, 0.0, worst, 1e-6)]
