"""Hard cases for the engine's numerical stability (issue 5).

``python -m dembench.stability`` runs every case at full size and prints a table
(case, measure, value, bound, pass, [note]); it exits with status 1 if any row
fails. ``--quick`` runs the reduced versions the test suite uses
(tests/stability). ``--case WORD`` runs only the cases whose function name
contains WORD (repeatable), ``--markdown PATH`` also writes the table as markdown.

The cases live in ``dembench.validation`` (``contacts``, ``shapes``, ``time_steps``,
``confinement``, ``long_runs``; what every case checks: ``validation.runs``); this
module is the suite's list and command line. The bounds, the reasons for them and
the measured table: docs/stability.md.
"""

from __future__ import annotations

import sys

from .validation.confinement import confinement_10mpa, corner_wedge
from .validation.contacts import parallel_edges, vertex_on_vertex_rest, vertex_vertex_impact
from .validation.harness import Bound, main as _main
from .validation.long_runs import guard_demo, long_undamped
from .validation.shapes import short_edges, size_ratio, slivers
from .validation.time_steps import high_speed_impact, stiffness_ratio, time_step_09

CASES = [vertex_vertex_impact, vertex_on_vertex_rest, parallel_edges, slivers, short_edges,
         size_ratio, time_step_09, stiffness_ratio, high_speed_impact, confinement_10mpa,
         corner_wedge, long_undamped, guard_demo]


def main(argv=None) -> int:
    return _main(argv, CASES, Bound, __doc__.splitlines()[0])


if __name__ == "__main__":
    sys.exit(main())
