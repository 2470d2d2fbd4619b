"""Verification of the engine against analytic results.

2D adaptations of the Chung & Ooi (2011) DEM benchmark tests plus checks of the
contact geometry and of the energy consistency of the contact law.
``python -m dembench.verify`` runs every case at full resolution and prints a
table (case, computed, analytic, error, tolerance, pass); it exits with status 1
if a case fails. ``--quick`` runs the reduced versions the test suite uses,
``--case WORD`` only the cases whose function name contains WORD (repeatable),
``--markdown PATH`` also writes the table as markdown.

The cases live in ``dembench.validation`` (``analytic``, ``assemblies``,
``contact_geometry``); this module is the suite's list and command line.
"""

from __future__ import annotations

import sys

from .validation.analytic import collisions, free_fall, incline, restitution, vertex_impact
from .validation.assemblies import energy_drift, settling_pile
from .validation.contact_geometry import area_derivatives, overlap_vs_shapely
from .validation.harness import Comparison, main as _main

CASES = [free_fall, restitution, collisions, incline, vertex_impact, settling_pile, energy_drift,
         overlap_vs_shapely, area_derivatives]


def main(argv=None) -> int:
    return _main(argv, CASES, Comparison, __doc__.splitlines()[0])


if __name__ == "__main__":
    sys.exit(main())
