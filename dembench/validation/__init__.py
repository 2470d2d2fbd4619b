"""The validation suite: a harness and the cases it runs, outside the engine's namespace.

Two suites share the harness; their command lines are ``python -m dembench.verify``
(against analytic results and naive references) and ``python -m dembench.stability``
(the hard cases for numerical stability; docs/stability.md)::

    harness.py           rows (Comparison, Bound), bounds, printed and markdown tables, main()
    standard.py          the standard pentagon and material, small polygon helpers
    reference.py         naive references: shapely overlaps, finite differences of the area
    analytic.py          verification: free fall, restitution, collisions, incline, vertex impact
    assemblies.py        verification: a settling pile, energy of an undamped packing
    contact_geometry.py  verification: overlap vs shapely, force and torque vs the potential
    runs.py              stability: Case and run_case (checks every case gets, thread windows)
    observers.py         stability: overlap, energy and chatter monitors, the compared state
    scenes.py            stability: odd shapes, boxes, overlap bounds, servo packings
    contacts.py          stability: vertex on vertex, nearly parallel edges
    shapes.py            stability: slivers, short edges, size ratio 10:1
    time_steps.py        stability: 0.9 x critical, stiffness numbers, high-speed impacts
    confinement.py       stability: 10 MPa, wedged in a platen's corner
    long_runs.py         stability: 1e6 undamped steps, the instability guard

A case is a function ``case(quick=False) -> list of rows``; adding one means writing
it in the module of its family and listing it in the suite's ``CASES``.
"""
