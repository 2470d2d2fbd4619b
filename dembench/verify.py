"""Verification of the engine against analytic results.

2D adaptations of the Chung & Ooi (2011) DEM benchmark tests plus checks of the
contact geometry and of the energy consistency of the contact law.
``python -m dembench.verify`` runs every case at full resolution and prints a
table (case, computed, analytic, error, tolerance, pass); it exits with status 1
if a case fails. ``--quick`` runs the reduced versions the test suite uses.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass

import numpy as np

from .engine import (ContactDamping, ContactFriction, ContactLaw, Gravity, LineWall, LocalDamping,
                     Particles, Scene, Simulation, Trigger)
from .engine.overlap import overlap, overlap_area_gradient
from .geometry import ShapeTable, pentagon, regular_polygon
from .packing import lattice_box

SIZE = 0.01          # equivalent diameter of the test pentagon, m
DENSITY = 2650.0     # kg/m^3
KN = 1e7             # normal stiffness, Pa
G = 9.81


@dataclass
class Row:
    case: str
    computed: float
    analytic: float
    error: float
    tolerance: float

    @property
    def passed(self) -> bool:
        return bool(np.isfinite(self.error) and self.error <= self.tolerance)


def _one(shape=None, pos=(0.0, 0.0), angle=0.0, vel=(0.0, 0.0), spin=0.0):
    shapes = ShapeTable.from_polygons([pentagon(SIZE) if shape is None else shape])
    return Particles(shapes, [0], [pos], [angle], [vel], [spin], density=DENSITY)


def _inradius(poly):
    """Distance from the centroid to the nearest edge line."""
    e = np.roll(poly, -1, axis=0) - poly
    n = np.column_stack([e[:, 1], -e[:, 0]]) / np.hypot(e[:, 0], e[:, 1])[:, None]
    return float(np.min(np.sum(n * poly, axis=1)))


# --------------------------------------------------------------------------- 1 free fall

def free_fall(quick=False):
    """Constant force: kick-drift-kick is exact, so only rounding remains."""
    p = _one(vel=(0.3, 2.0), spin=1.5)
    sim = Simulation(Scene(p, ContactLaw(KN), effects=[Gravity((0.0, -G))]))
    n = 2000 if quick else 20000
    sim.run(n)
    t = n * sim.dt
    y = 2.0 * t - 0.5 * G * t * t
    vy = 2.0 - G * t
    scale_y = 2.0 * t + 0.5 * G * t * t
    return [Row("free fall: height", sim.pos[0, 1], y, abs(sim.pos[0, 1] - y) / scale_y, 1e-10),
            Row("free fall: velocity", sim.vel[0, 1], vy, abs(sim.vel[0, 1] - vy) / (G * t), 1e-10),
            Row("free fall: angle", sim.ang[0], 1.5 * t, abs(sim.ang[0] - 1.5 * t) / (1.5 * t),
                1e-10)]


# --------------------------------------------------------------------------- 2 restitution

def _flat_drop(e, safety_factor=0.2):
    poly = pentagon(SIZE)
    r_in = _inradius(poly)
    v0 = 0.5
    p = _one(pos=(0.0, r_in + 1e-4 * SIZE), vel=(0.0, -v0))
    effects = [ContactDamping(e)] if e < 1.0 else []
    sim = Simulation(Scene(p, ContactLaw(KN), [LineWall((0.0, 0.0), (0.0, 1.0))], effects),
                     safety_factor=safety_factor)
    touched = False
    for _ in range(200000):
        sim.run(1)
        in_contact = sim.neighbours.wall_contacts["overlap"].size and \
            sim.neighbours.wall_contacts["overlap"][0] > 0.0
        touched = touched or in_contact
        if touched and not in_contact:
            break
    return sim.vel[0, 1] / v0, sim


def restitution(quick=False):
    rows = []
    _, sim = _flat_drop(1.0)
    ke_ratio = sim.energy()["kinetic"] / (0.5 * sim.mass[0] * 0.5 ** 2)
    rows.append(Row("flat drop e=1: rebound/impact kinetic energy", ke_ratio, 1.0,
                    abs(ke_ratio - 1.0), 0.005))
    # The dashpot sees half-step velocities, so the restitution converges as O(dt): at
    # the default 0.2 x critical step (~8 steps per contact) e = 0.3 comes out as 0.32;
    # at 0.05 x critical within 0.6 % for all three.
    for e in ((0.5,) if quick else (0.3, 0.5, 0.8)):
        measured, _ = _flat_drop(e, safety_factor=0.05)
        rows.append(Row(f"flat drop e={e} (dt = 0.05 critical): measured restitution",
                        measured, e, abs(measured - e) / e, 0.02))
    return rows


# --------------------------------------------------------------------------- 3 momentum

def _momenta(sim):
    m = sim.mass * sim.density_scaling
    inertia = sim.inertia * sim.density_scaling
    lin = np.sum(m[:, None] * sim.vel, axis=0)
    ang = float(np.sum(m * (sim.pos[:, 0] * sim.vel[:, 1] - sim.pos[:, 1] * sim.vel[:, 0])
                       + inertia * sim.spin))
    return lin, ang


def collisions(quick=False):
    rows = []
    shapes = ShapeTable.from_polygons([pentagon(SIZE), pentagon(0.8 * SIZE, 1.3)])
    for name, offset, angles, spins in (("head-on", 0.0, (0.0, np.pi), (0.0, 0.0)),
                                        ("oblique", 0.4 * SIZE, (0.3, 1.1), (20.0, -35.0))):
        p = Particles(shapes, [0, 1], [[-SIZE, 0.0], [SIZE, offset]], angles,
                      [[1.0, 0.0], [-1.5, 0.1]], spins, density=DENSITY)
        sim = Simulation(Scene(p, ContactLaw(KN), [],
                               [ContactFriction(0.5), ContactDamping(0.6)]))
        lin0, ang0 = _momenta(sim)
        scale_l = float(np.sum(sim.mass * np.hypot(*sim.vel.T)))
        scale_a = float(np.sum(sim.mass * np.hypot(*sim.pos.T) * np.hypot(*sim.vel.T)))
        sim.run(4000 if quick else 20000)
        lin, ang = _momenta(sim)
        touched = sim.energy()["viscous_loss"] > 0.0
        rows.append(Row(f"{name} collision: linear momentum", float(np.hypot(*lin)),
                        float(np.hypot(*lin0)), np.hypot(*(lin - lin0)) / scale_l
                        if touched else np.inf, 1e-10))
        rows.append(Row(f"{name} collision: angular momentum", ang, ang0,
                        abs(ang - ang0) / scale_a if touched else np.inf, 1e-10))
    return rows


# --------------------------------------------------------------------------- 4 incline

def _on_incline(theta_deg, mu, seconds, settle_seconds):
    """Pentagon resting on a face on a plane inclined by theta (gravity rotated instead).

    At rest, the moment of the friction force about the centroid is balanced by
    the normal force moving downhill, which here means the face tilting until
    the chord midpoint has moved by tan(theta) * inradius. That rocking mode is
    overdamped (time constant ~0.15 s here), so the drift is measured after
    ``settle_seconds``.
    """
    theta = np.radians(theta_deg)
    poly = pentagon(SIZE)
    r_in = _inradius(poly)
    mass = DENSITY * float(ShapeTable.from_polygons([poly]).area[0])
    face = KN * (np.max(np.hypot(*(np.roll(poly, -1, 0) - poly).T)) / SIZE) ** 2
    sink = mass * G * np.cos(theta) / face
    p = _one(pos=(0.0, r_in - sink))
    g = (G * np.sin(theta), -G * np.cos(theta))
    sim = Simulation(Scene(p, ContactLaw(KN), [LineWall((0.0, 0.0), (0.0, 1.0), name="plane")],
                           [Gravity(g), ContactFriction(mu), ContactDamping(0.3)]))
    sim.run(int(settle_seconds / sim.dt))
    t, x = [], []
    sim.run(int(seconds / sim.dt), triggers=[Trigger(10, lambda s: (t.append(s.time),
                                                                    x.append(s.pos[0, 0])))])
    return np.array(t), np.array(x), theta


def incline(quick=False):
    mu = 0.5
    seconds = 0.2 if quick else 1.0
    t, x, theta = _on_incline(20.0, mu, seconds, 2.0 if quick else 4.0)
    drift = float(np.ptp(x)) / SIZE
    rows = [Row("incline 20 deg, mu=0.5 (tan < mu): drift / size over "
                f"{seconds:g} s", drift, 0.0, drift, 1e-6)]
    mu = 0.3
    t, x, theta = _on_incline(30.0, mu, 0.1 if quick else 0.3, 0.05)
    acc = 2.0 * np.polyfit(t - t[0], x, 2)[0]
    expected = G * (np.sin(theta) - mu * np.cos(theta))
    rows.append(Row("incline 30 deg, mu=0.3 (tan > mu): acceleration, m/s^2", acc, expected,
                    abs(acc - expected) / expected, 0.01))
    return rows


# --------------------------------------------------------------------------- 5 vertex impact

def vertex_impact(quick=False):
    poly = pentagon(SIZE)
    rc = float(np.max(np.hypot(*poly.T)))
    # A vertex points down when the shape is turned by pi (its top vertex is at +y).
    p = _one(pos=(0.0, rc + 1e-3 * SIZE), angle=np.pi + 0.2, vel=(0.4, -0.8), spin=30.0)
    sim = Simulation(Scene(p, ContactLaw(KN), [LineWall((0.0, 0.0), (0.0, 1.0))],
                           [ContactFriction(0.0)]))
    e0 = sim.energy()["kinetic"]
    max_force = 0.0
    touched = False
    for _ in range(20000):
        sim.run(1)
        max_force = max(max_force, float(np.abs(sim.force).max()))
        wall = sim.neighbours.wall_contacts["overlap"]
        touched = touched or wall.size and wall[0] > 0
        if touched and sim.pos[0, 1] > rc + 2e-3 * SIZE:
            break
    e1 = sim.energy()["kinetic"]
    finite = np.isfinite(max_force)
    return [Row("vertex-first spinning impact e=1 mu=0: kinetic energy after/before", e1 / e0,
                1.0, abs(e1 / e0 - 1.0) if touched and finite else np.inf, 0.005)]


# --------------------------------------------------------------------------- 6 settling pile

def settling_pile(quick=False):
    n = 120 if quick else 600
    particles, walls = lattice_box(n, SIZE, spacing=1.15, width=12 if quick else 20,
                                   size_spread=0.2, seed=3)
    top = walls[2]
    walls = [LineWall(w.point, w.normal, friction=0.0 if w.name in ("left", "right") else None,
                      name=w.name) for w in walls if w is not top]
    sim = Simulation(Scene(particles, ContactLaw(KN), walls,
                           [Gravity(), ContactFriction(0.5), ContactDamping(0.3),
                            LocalDamping(0.7)]))
    eg0 = sim.energy()["gravitational"]
    weight = float(np.sum(sim.mass)) * G
    released = np.inf
    ke = np.inf
    for _ in range(60 if quick else 120):
        sim.run(1000)
        e = sim.energy()
        released = eg0 - e["gravitational"]
        ke = e["kinetic"]
        if ke < 1e-9 * released:
            break
    floor = float(sim.wall_force("bottom")[1])
    floor = -floor
    return [Row(f"pile of {n}: final kinetic / potential energy released", ke / released, 0.0,
                ke / released, 1e-8),
            Row(f"pile of {n}: floor reaction / total weight", floor / weight, 1.0,
                abs(floor / weight - 1.0), 0.005)]


# --------------------------------------------------------------------------- 7 energy drift

def energy_drift(quick=False):
    """A frictionless packing compressed by servo walls to 10 kPa, then run undamped.

    Random velocities (rms 0.05 m/s, zero momentum) give it kinetic energy; the
    walls are then fixed and nothing feeds or removes energy.
    """
    from .packing import compressed_box

    n = 200 if quick else 1200
    steps = 4000 if quick else 20000
    particles, walls, _ = compressed_box(
        n, SIZE, pressure=1e4, normal_stiffness=KN, friction=0.0, size_spread=0.2, seed=5,
        tolerance=0.05, max_steps=60_000, wall_speed=2.5e-4 * np.sqrt(n / 1000.0),
        kinetic_tolerance=1e-3, precompress=0.02, precompress_z=2.5, precompress_steps=300)
    rng = np.random.default_rng(5)
    vel = rng.normal(0.0, 0.05 / np.sqrt(2.0), (n, 2))
    vel -= vel.mean(axis=0)
    particles.velocities = vel
    sim = Simulation(Scene(particles, ContactLaw(KN), walls, []))
    e = sim.energy()
    e0 = e["kinetic"] + e["elastic"]
    z = sim.coordination_number()
    worst = 0.0
    for _ in range(steps // 500):
        sim.run(500)
        e = sim.energy()
        worst = max(worst, abs(e["kinetic"] + e["elastic"] - e0) / e0)
    return [Row(f"undamped frictionless dense packing of {n} (z={z:.2f}), {steps} steps: "
                "max |E - E0| / E0", worst, 0.0, worst, 0.005)]


# --------------------------------------------------------------------------- 8, 9 geometry

def random_convex_polygon(rng, n_max=12, scale=1.0, center=(0.0, 0.0)):
    """A random convex polygon: sorted random angles on a jittered ellipse."""
    n = int(rng.integers(3, n_max + 1))
    while True:
        a = np.sort(rng.uniform(0.0, 2.0 * np.pi, n))
        r = scale * rng.uniform(0.6, 1.0, n)
        pts = np.column_stack([r * np.cos(a), r * np.sin(a)] )
        from scipy.spatial import ConvexHull
        try:
            hull = ConvexHull(pts)
        except Exception:  # degenerate draws (collinear points) are redrawn
            continue
        poly = pts[hull.vertices] + np.asarray(center)
        if len(poly) >= 3:
            return poly


def overlap_vs_shapely(quick=False):
    import shapely.geometry as sg
    rng = np.random.default_rng(11)
    worst_a = worst_c = 0.0
    count = 0
    # the centroid error is relative to the polygons' size: a position's relative error
    for _ in range(300 if quick else 5000):
        p = random_convex_polygon(rng)
        q = random_convex_polygon(rng, scale=rng.uniform(0.3, 1.5),
                                  center=rng.uniform(-1.5, 1.5, 2))
        ref = sg.Polygon(p).intersection(sg.Polygon(q))
        o = overlap(p, q)
        if ref.area < 1e-4 * min(sg.Polygon(p).area, sg.Polygon(q).area):
            continue  # slivers: ill-conditioned for any method (see the tests)
        count += 1
        worst_a = max(worst_a, abs(o["area"] - ref.area) / ref.area)
        c = np.array(ref.centroid.coords[0])
        scale = max(np.ptp(p, axis=0).max(), np.ptp(q, axis=0).max())
        worst_c = max(worst_c, np.hypot(*(o["centroid"] - c)) / scale)
    return [Row(f"overlap area vs shapely ({count} random pairs): max rel. error", worst_a, 0.0,
                worst_a, 1e-9),
            Row(f"overlap centroid vs shapely ({count} pairs): max error / polygon size",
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

        def area(dx=0.0, dy=0.0, th=0.0):
            rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
            return overlap(p, q0 @ rot.T + c + [dx, dy])["area"]

        fd = np.array([(area(h) - area(-h)) / (2 * h), (area(0, h) - area(0, -h)) / (2 * h),
                       (area(th=h) - area(th=-h)) / (2 * h)])
        exact = np.array([grad[0], grad[1], dth])
        scale = np.linalg.norm(exact) + 1e-300
        worst = max(worst, float(np.max(np.abs(fd - exact))) / scale)
        count += 1
    return [Row(f"force and torque = -dU/dx, -dU/dtheta ({count} random pairs): max rel. "
                "error vs finite differences", worst, 0.0, worst, 1e-6)]


CASES = [free_fall, restitution, collisions, incline, vertex_impact, settling_pile, energy_drift,
         overlap_vs_shapely, area_derivatives]


def run_all(quick=False, stream=sys.stdout):
    rows = []
    header = f"{'case':<78} {'computed':>13} {'analytic':>13} {'error':>10} {'tol':>8} pass"
    print(header, file=stream)
    print("-" * len(header), file=stream)
    for case in CASES:
        t0 = time.perf_counter()
        for r in case(quick=quick):
            rows.append(r)
            print(f"{r.case:<78.78} {r.computed:>13.6g} {r.analytic:>13.6g} {r.error:>10.3g} "
                  f"{r.tolerance:>8.1g} {'yes' if r.passed else 'NO'}", file=stream, flush=True)
        print(f"{'':<78} ({case.__name__}: {time.perf_counter() - t0:.1f} s)", file=stream)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reduced sizes, as in the test suite")
    args = ap.parse_args(argv)
    rows = run_all(quick=args.quick)
    failed = [r for r in rows if not r.passed]
    print(f"\n{len(rows) - len(failed)} passed, {len(failed)} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
