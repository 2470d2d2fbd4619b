"""Stability cases of the time step and the stiffness: 0.9 x critical, k_n / sigma0 = 10 ... 1e6,
and impacts too fast for the step."""

from __future__ import annotations

import re

import numpy as np

from ..engine import ContactFriction, ContactLaw, Particles, Scene, Simulation, Trigger
from ..geometry import ShapeTable, pentagon
from ..packing import lattice_box
from ..presets import LOADING, MATERIAL
from .harness import information, upper
from .observers import Chatter, FollowCritical, overlap_fraction
from .runs import CLEAR_STOP, Case, run_case, window
from .scenes import (OVERLAP_NOTE, ServoPacking, box_domain, coefficient, energy_overlap_bound,
                     wall_work_scale)
from .standard import DENSITY, KN, SIZE, circumradius, inradius


def time_step_09(quick=False):
    """Dense undamped gases and a frictional servo packing at dt = 0.9 x the critical step.

    The critical step is that of the current contacts (``critical_time_step``),
    which shortens as the gas clusters or the packing is compressed; dt follows it
    (``FollowCritical``), since a fixed dt would be stopped by the time-step check.
    """
    rows = []
    n = 64 if quick else 300
    variants = [("mu=0", [])] + ([] if quick else [("mu=0.5", [ContactFriction(0.5)])])
    for label, effects in variants:
        name = f"dt = 0.9 critical, undamped packing, {label}"
        particles, walls = lattice_box(n, SIZE, spacing=0.97, size_spread=0.2, seed=5,
                                       speed=0.3)
        domain = box_domain(walls, SIZE)

        def make(parallel, effects=effects):
            particles, walls = lattice_box(n, SIZE, spacing=0.97, size_spread=0.2, seed=5,
                                           speed=0.3)
            return (Simulation(Scene(particles, ContactLaw(KN), walls, list(effects)),
                               safety_factor=0.9, parallel=parallel, domain=domain),
                    [FollowCritical(0.9).trigger()])

        sim0, _ = make(False)
        e0 = sim0.energy()
        total = e0["kinetic"] + e0["elastic"]
        s_bound = energy_overlap_bound(total, KN / float(sim0.bodies.size.max()) ** 2,
                                       sim0.bodies.area.min())
        steps = 5000 if quick else 50000

        def extra(sim, mon, name=name, total=total):
            e = sim.energy()
            return [upper(name, "|balance error| / initial energy at the end",
                          abs(e["balance_error"]) / total, 1e-2,
                          f"z = {sim.coordination_number():.2f}")]

        rows += run_case(Case(name, make, steps, domain, lambda s, t=total: t, 5e-2,
                              min(s_bound, 0.25),
                              overlap_note="c S^2/2 <= initial energy",
                              energy_note="scale: initial kinetic + elastic", every=5,
                              det_steps=window(quick), det_start=steps // 2, extra=extra))
    # a frictional packing under load, where every particle has several sticking contacts,
    # and (full mode) a frictionless one at k_n/sigma0 = 10, where vertex overlaps are deep
    # and vertex contacts stiffen with their chord
    variants = [(0.9, 1e4, 0.3)] + ([] if quick else [(0.5, 1e4, 0.3), (0.9, 10.0, 0.0)])
    for sf, ratio, mu in variants:
        # at k_n/sigma0 = 10 equilibrium needs overlaps near the default guard's 25 %
        packing = ServoPacking(36 if quick else 144, KN / ratio, KN, friction=mu,
                               safety_factor=sf, check_every=200,
                               guard=0.4 if ratio <= 10.0 else 0.25)
        name = f"dt = {sf:g} critical, servo packing k_n/sigma0 = {ratio:g}, mu={mu:g}"

        def make(parallel, packing=packing, sf=sf):
            sim, triggers = packing.make(parallel)
            return sim, triggers + [FollowCritical(sf).trigger()]

        steps = 8000 if quick else 40000
        _, walls = packing.scene()

        chatter = Chatter()

        def extra(sim, mon, name=name, chatter=chatter):
            e = sim.energy()
            return [upper(name, "tangential springs reversing sign per contact-step",
                          chatter.fraction, 0.05,
                          f"{chatter.samples} contact-steps; friction loss / wall work "
                          f"{e['friction_loss'] / e['wall_work']:.3g}, local damping loss / "
                          f"wall work {e['local_damping_loss'] / e['wall_work']:.3g}")]

        rows += run_case(Case(name, make, steps, box_domain(walls, SIZE),
                              wall_work_scale, 1e-2, packing.overlap_bound,
                              overlap_note=OVERLAP_NOTE,
                              energy_note="scale: work done by the walls", every=20,
                              det_steps=window(quick), on_resume=packing.follow,
                              det_align=packing.check_every, extra=extra,
                              observers=[packing.stress_observer(), Trigger(1, chatter)]))
    return rows


def stiffness_ratio(quick=False):
    """Servo compression to sigma0 with k_n / sigma0 = 10 ... 1e6 (default time step).

    At k_n / sigma0 = 10 equilibrium needs overlaps beyond the guard's 25 % of
    the area (vertex overlaps scale as (sigma0 / k_n)^(2/3)): a clean stop by the
    guard is the expected outcome there, and what is checked before it.
    """
    rows = []
    n = 36 if quick else 144
    kn = 1e8
    ratios = (10.0, 1e3, 1e6) if quick else (10.0, 1e2, 1e3, 1e4, 1e5, 1e6)
    for ratio in ratios:
        packing = ServoPacking(n, kn / ratio, kn, check_every=200)
        name = f"k_n/sigma0 = {ratio:g}, servo compression"
        steps = 15000 if quick else 60000
        steps -= steps % packing.check_every
        _, walls = packing.scene()
        guard_ok = ratio <= 10.0

        def extra(sim, mon, name=name, packing=packing):
            sx, sy = packing.stresses(sim)
            p = packing.pressure
            scaling = 2.9e-2 * (1e3 * p / packing.kn) ** (2 / 3)
            return [information(name, "wall stresses / sigma0 at the end (information)",
                                0.5 * (sx + sy) / p,
                                f"sxx/p={sx / p:.3f}, syy/p={sy / p:.3f}, "
                                f"z={sim.coordination_number():.2f}, step {sim.step}, largest "
                                f"wall stress {packing.max_stress / p:.3g} sigma0"),
                    information(name, "max overlap / area at the end (information)",
                                overlap_fraction(sim),
                                f"scaling 2.9e-2 (1e3 sigma0/k_n)^(2/3) = {scaling:.3g}")]

        case = Case(name, packing.make, steps, box_domain(walls, SIZE), wall_work_scale, 1e-2,
                    packing.overlap_bound, overlap_note=OVERLAP_NOTE,
                    energy_note="scale: work done by the walls", every=20,
                    det_steps=window(quick), extra=extra, allow_guard_stop=guard_ok,
                    on_resume=packing.follow, det_align=packing.check_every,
                    observers=[packing.stress_observer()])
        r = run_case(case)
        if guard_ok:
            err = case.results["error"]
            msg = str(err) if err is not None else ""
            clear = bool(re.match(CLEAR_STOP, msg))
            r.append(upper(name, "outcome: completed, or stopped by the guard with a clear "
                                 "message (0 = yes)", 0 if (err is None or clear) else 1, 0,
                           msg[:150] or "completed"))
        rows += r
    return rows


def at_settings(quick=False, stiffness_ratio=MATERIAL.normal_stiffness / LOADING.sigma3,
                safety_factor=LOADING.safety_factor, restitution=MATERIAL.restitution,
                local_damping=LOADING.local_damping, friction=MATERIAL.friction):
    """A frictional servo compression at an experiment's settings (e.g. a preset's).

    The biaxial experiment's contact damping, local damping, friction and time-step
    safety factor, at k_n / sigma0 = ``stiffness_ratio``, by default the main job's
    (``dembench.presets``: k_n / sigma0 = 3e4, 0.7 x critical, e = 0.2): the overlap
    bound at its stiffness, the energy balance with the dashpots' losses booked, the
    thread determinism, and that the guards (overlap, step) stay silent at its step.
    ``python -m dembench.stability --stiffness-ratio R --safety-factor S ...`` runs it.
    """
    n = 36 if quick else 144
    kn = 1e8
    packing = ServoPacking(n, kn / stiffness_ratio, kn, friction=friction,
                           safety_factor=safety_factor, restitution=restitution,
                           local_damping=local_damping, check_every=200)
    name = (f"k_n/sigma0 = {stiffness_ratio:g}, {safety_factor:g} x critical, e = "
            f"{restitution:g}, local {local_damping:g}")
    steps = 15000 if quick else 60000
    steps -= steps % packing.check_every
    _, walls = packing.scene()

    def extra(sim, mon):
        sx, sy = packing.stresses(sim)
        p = packing.pressure
        return [information(name, "wall stresses / sigma0 at the end (information)",
                            0.5 * (sx + sy) / p,
                            f"sxx/p={sx / p:.3f}, syy/p={sy / p:.3f}, "
                            f"z={sim.coordination_number():.2f}, dt = {sim.dt:.3g} s, "
                            f"largest wall stress {packing.max_stress / p:.3g} sigma0")]

    return run_case(Case(name, packing.make, steps, box_domain(walls, SIZE), wall_work_scale,
                         1e-2, packing.overlap_bound, overlap_note=OVERLAP_NOTE,
                         energy_note="scale: work done by the walls", every=20,
                         det_steps=window(quick), extra=extra, on_resume=packing.follow,
                         det_align=packing.check_every, observers=[packing.stress_observer()]))


def high_speed_impact(quick=False):
    """Approach speed such that the overlap after one step is 20 % of the area.

    Each pentagon then moves 0.12 (face-face) or 0.17 (vertex-face) of its size
    per step, above the default ``guard_step_fraction`` 0.1, so the step guard
    stops the run before the contact, whatever the overlap guard: at that speed
    the overlap guard alone (raised to 0.9) lets the pentagons pass through each
    other (their kinetic energy exceeds the largest the contact can store).
    """
    rows = []
    shapes = ShapeTable.from_polygons([pentagon(SIZE)])
    poly = shapes.polygon(0)
    area = float(shapes.area[0])
    edge = float(shapes.max_edge[0])
    r_in = inradius(poly)
    rc = circumradius(poly)
    gap = 1e-6 * SIZE
    probe = Simulation(Scene(Particles(shapes, [0], [[0.0, 0.0]], density=DENSITY),
                             ContactLaw(KN)))
    dt = probe.dt
    t54 = np.tan(np.radians(54.0))
    variants = [
        # face on face: S = l d (pentagon 0 turned face up, pentagon 1 face down)
        ("face-face", 2.0 * r_in + gap, (np.pi, 0.0), 0.2 * area / edge),
        # vertex into face: S = tan(54) d^2
        ("vertex-face", r_in + rc + gap, (0.0, 0.0), np.sqrt(0.2 * area / t54)),
    ]
    guards = (0.25,) if quick else (0.25, 0.5, 0.9)
    for label, dist, angles, depth in variants:
        v_rel = (depth + gap) / dt
        for guard in guards:
            name = f"high-speed impact {label}, v = {v_rel:.3g} m/s, guard {guard:g}"

            def make(parallel, dist=dist, angles=angles, v_rel=v_rel, guard=guard):
                p = Particles(shapes, [0, 0], [[0.0, 0.0], [0.0, dist]], list(angles),
                              [[0.0, 0.5 * v_rel], [0.0, -0.5 * v_rel]], density=DENSITY)
                return Simulation(Scene(p, ContactLaw(KN)), parallel=parallel,
                                  guard_overlap_fraction=guard,
                                  domain=(-1.0, -1.0, 1.0, 1.0)), []

            sim0, _ = make(False)
            k0 = sim0.energy()["kinetic"]
            s_bound = energy_overlap_bound(k0 * 1.001, coefficient(SIZE), area)

            case = Case(name, make, 400, (-1.0, -1.0, 1.0, 1.0), lambda s, k0=k0: k0, 1e-3,
                        max(min(s_bound, guard), 0.0),
                        overlap_note="the guard's limit (or c S^2/2 <= kinetic energy)",
                        energy_note="scale: initial kinetic energy", allow_guard_stop=True,
                        det_steps=400, det_start=0)
            r = run_case(case)
            err = case.results["error"]
            sim = case.results["sim"]
            if err is None:
                e = sim.energy()
                r.append(upper(name, "outcome: resolved, |kinetic after - before| / before",
                               abs(e["kinetic"] - k0) / k0, 1e-3,
                               f"max overlap {case.results['monitor'].max_overlap:.3g}"))
            else:
                msg = str(err)
                clear = bool(re.match(CLEAR_STOP, msg))
                r.append(upper(name, "outcome: stopped by the guard, message names step and "
                                     "particles (0 = yes)", 0 if clear else 1, 0, msg[:150]))
            # the guard may stop the run only by its limit: the overlap row above
            # then compares the worst overlap seen (before the stop) with the limit
            rows += r
    return rows
