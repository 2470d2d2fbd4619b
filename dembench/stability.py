"""Hard cases for the engine's numerical stability (issue 5).

``python -m dembench.stability`` runs every case at full size and prints a table
(case, measure, value, bound, pass, [note]); it exits with status 1 if any row
fails. ``--quick`` runs the reduced versions the test suite uses
(tests/stability). ``--case WORD`` runs only the cases whose function name
contains WORD (repeatable), ``--markdown PATH`` also writes the table as markdown.
``--stiffness-ratio R --safety-factor S [--restitution E] [--local-damping A]``
runs instead the one case at an experiment's settings (``at_settings``: a damped,
frictional servo compression at k_n / sigma0 = R and dt = S x critical), as the
accuracy study does for each preset (experiments/accuracy_cost.py stability).

The cases live in ``dembench.validation`` (``contacts``, ``shapes``, ``time_steps``,
``confinement``, ``long_runs``; what every case checks: ``validation.runs``); this
module is the suite's list and command line. The bounds, the reasons for them and
the measured table: docs/stability.md.
"""

from __future__ import annotations

import argparse
import functools
import sys

from .presets import LOADING, MATERIAL
from .validation.confinement import confinement_10mpa, corner_wedge
from .validation.contacts import parallel_edges, vertex_on_vertex_rest, vertex_vertex_impact
from .validation.harness import Bound, main as _main
from .validation.long_runs import guard_demo, long_undamped
from .validation.shapes import short_edges, size_ratio, slivers
from .validation.time_steps import at_settings, high_speed_impact, stiffness_ratio, time_step_09

CASES = [vertex_vertex_impact, vertex_on_vertex_rest, parallel_edges, slivers, short_edges,
         size_ratio, time_step_09, stiffness_ratio, high_speed_impact, confinement_10mpa,
         corner_wedge, long_undamped, guard_demo]


SETTING_RANGES = {"stiffness_ratio": (lambda v: 10.0 <= v <= 1e7, "[10, 1e7]"),
                  "safety_factor": (lambda v: 0.0 < v <= 1.0, "(0, 1]"),
                  "restitution": (lambda v: 0.0 < v <= 1.0, "(0, 1]"),
                  "local_damping": (lambda v: 0.0 <= v < 1.0, "[0, 1)")}
"""The settings ``at_settings`` takes from the command line: (allowed, its range as text)."""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(add_help=False)
    for name in SETTING_RANGES:
        ap.add_argument("--" + name.replace("_", "-"), type=float,
                        default={"restitution": MATERIAL.restitution,
                                 "local_damping": LOADING.local_damping}.get(name))
    settings, rest = ap.parse_known_args(argv)
    if (settings.stiffness_ratio is None) != (settings.safety_factor is None):
        ap.error("--stiffness-ratio and --safety-factor go together (both or neither)")
    cases = CASES
    if settings.stiffness_ratio is not None:
        for name in SETTING_RANGES:
            value = getattr(settings, name)
            allowed, text = SETTING_RANGES[name]
            if not allowed(value):
                ap.error(f"--{name.replace('_', '-')} = {value:g}: allowed range {text}")
        case = functools.partial(at_settings, **{n: getattr(settings, n) for n in SETTING_RANGES})
        case.__name__ = "at_settings"
        cases = [case]
    return _main(rest, cases, Bound, __doc__.splitlines()[0])


if __name__ == "__main__":
    sys.exit(main())
