"""Private numba kernels of one time step; they take only arrays and scalars.

Effects are passed as ``None`` or as a small float64 array. numba compiles one
specialisation per combination and removes the branches of an effect passed as
``None`` at compile time, so an effect a scene does not name costs nothing.

Parallel loops run over particles or over pairs and each iteration writes only
its own rows; per-particle sums are gathered in a fixed order (pair index
order), so results are bitwise independent of the thread count.
"""

from __future__ import annotations

import numpy as np

import numba

from .._numba import OneThread, ThreadChoice, dual, njit, prange
from .overlap import edge_planes, halfplane_overlap, polygon_overlap

LINE_WALL = 0
POLYGON_WALL = 1

STEP_KERNELS = ("kick_drift", "world_geometry", "pair_forces", "wall_forces", "gather_kick")
"""The ``dual`` kernels a simulation calls (bound as ``sim._<name>``)."""

NEIGHBOUR_KERNELS = ("verlet_pairs", "carry_history", "wall_candidates", "particle_pair_csr")
"""The kernels a neighbour-list rebuild calls (``neighbour_kernels``)."""

OTHER_STEP_KERNELS = ("reduce_wall_loads", "membrane_chain", "membrane_loads")
"""The other kernels a step may call: the walls' loads, the membrane's chain and loads."""

ADAPTIVE_MIN_PARTICLES = 1000
"""Below this many particles the default is the serial kernels (see ``step_kernels``)."""


def step_kernels(n_particles: int, parallel: bool | None):
    """The ``STEP_KERNELS`` for a scene of ``n_particles``: ({name: callable}, choice).

    True: the parallel variants on all numba threads. False: one thread; from
    ``ADAPTIVE_MIN_PARTICLES`` on the parallel variants on one thread
    (``OneThread``, faster code), below the serial ones (no thread pool).
    None: from ``ADAPTIVE_MIN_PARTICLES`` on and with more than one numba thread
    one ``ThreadChoice`` for all of them (one thread or all, re-measured on whole
    steps as the run goes), returned as ``choice``; else as False, and ``choice``
    is None. Results are bitwise the same in every case.
    """
    big = n_particles >= ADAPTIVE_MIN_PARTICLES
    if parallel is None and big and numba.get_num_threads() > 1:
        choice = ThreadChoice()
        return {name: choice.kernel(globals()[name]) for name in STEP_KERNELS}, choice
    if parallel:
        return {name: globals()[name].parallel for name in STEP_KERNELS}, None
    if big:
        return {name: OneThread(globals()[name]) for name in STEP_KERNELS}, None
    return {name: globals()[name].serial for name in STEP_KERNELS}, None


def neighbour_kernels() -> dict:
    """{name: callable} of the ``NEIGHBOUR_KERNELS``; ``carry_history`` is :func:`carry`."""
    return dict(verlet_pairs=verlet_pairs, carry_history=carry, wall_candidates=wall_candidates,
                particle_pair_csr=particle_pair_csr)


def simulation_kernels(n_particles: int, parallel: bool | None):
    """({name: callable} of every kernel a simulation's step calls, choice).

    The ``STEP_KERNELS`` in the variants ``step_kernels`` chooses (with its
    ``ThreadChoice`` or None), the ``NEIGHBOUR_KERNELS`` and the
    ``OTHER_STEP_KERNELS``: ``Simulation.kernels`` and ``Simulation.thread_choice``.
    """
    out, choice = step_kernels(n_particles, parallel)
    out.update(neighbour_kernels())
    out.update({name: globals()[name] for name in OTHER_STEP_KERNELS})
    return out, choice


# --------------------------------------------------------------------------- integrator

@njit
def _kick(i, h, vel, spin, force, torque, inv_mass, inv_inertia, viscous_force, local_force,
          friction_force, viscous_loss, local_loss, friction_work, external_force,
          external_work):
    """Half kick of particle i by h = dt/2, booking the work of its non-conservative forces.

    A kick changes the kinetic energy by exactly F . (v_before + v_after)/2 * h,
    which splits linearly over the parts of F; booking the dissipative parts, the
    tangential (spring-slider) forces and the boundary loads this way makes the
    energy balance exact for them, whatever the time step.
    """
    vx0 = vel[i, 0]
    vy0 = vel[i, 1]
    w0 = spin[i]
    vel[i, 0] = vx0 + h * force[i, 0] * inv_mass[i]
    vel[i, 1] = vy0 + h * force[i, 1] * inv_mass[i]
    spin[i] = w0 + h * torque[i] * inv_inertia[i]
    mx = 0.5 * (vx0 + vel[i, 0])
    my = 0.5 * (vy0 + vel[i, 1])
    mw = 0.5 * (w0 + spin[i])
    viscous_loss[i] -= h * (viscous_force[i, 0] * mx + viscous_force[i, 1] * my
                            + viscous_force[i, 2] * mw)
    local_loss[i] -= h * (local_force[i, 0] * mx + local_force[i, 1] * my
                          + local_force[i, 2] * mw)
    if friction_force is not None:
        friction_work[i] += h * (friction_force[i, 0] * mx + friction_force[i, 1] * my
                                 + friction_force[i, 2] * mw)
    if external_force is not None:
        external_work[i] += h * (external_force[i, 0] * mx + external_force[i, 1] * my
                                 + external_force[i, 2] * mw)


@dual
def kick_drift(dt, pos, ang, vel, spin, force, torque, inv_mass, inv_inertia, viscous_force,
               local_force, friction_force, viscous_loss, local_loss, friction_work,
               external_force, external_work, ref_pos, disp2, local_vertices, shape_nv, shape,
               wv, wn, wo, radius, size, step_fraction):
    """First half kick, full drift, world geometry; disp2[i] = |x_i - ref_i|^2.

    Returns the number of particles whose vertices may move by more than
    ``step_fraction`` of their size in this drift: dt (|v| + |w| r) > f size.

    ``viscous_force`` and ``local_force`` (N, 3) are the dissipative parts
    (fx, fy, torque) of the force of the previous evaluation, ``friction_force``
    (N, 3) or None its tangential spring-slider part, whose work is booked in
    ``friction_work``; ``external_force`` (N, 3) or None the boundary loads
    (membrane) whose work is booked in ``external_work``.
    """
    n = pos.shape[0]
    n_fast = 0
    for i in prange(n):
        _kick(i, 0.5 * dt, vel, spin, force, torque, inv_mass, inv_inertia, viscous_force,
              local_force, friction_force, viscous_loss, local_loss, friction_work,
              external_force, external_work)
        reach = dt * (np.sqrt(vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1])
                      + abs(spin[i]) * radius[i])
        if not reach <= step_fraction * size[i]:
            n_fast += 1
        pos[i, 0] += dt * vel[i, 0]
        pos[i, 1] += dt * vel[i, 1]
        ang[i] += dt * spin[i]
        dx = pos[i, 0] - ref_pos[i, 0]
        dy = pos[i, 1] - ref_pos[i, 1]
        disp2[i] = dx * dx + dy * dy
        _world_geometry(i, pos, ang, local_vertices, shape_nv, shape, wv, wn, wo)
    return n_fast


@njit
def _world_geometry(i, pos, ang, local_vertices, shape_nv, shape, wv, wn, wo):
    s = shape[i]
    nv = shape_nv[s]
    c = np.cos(ang[i])
    sn = np.sin(ang[i])
    for k in range(nv):
        lx = local_vertices[s, k, 0]
        ly = local_vertices[s, k, 1]
        wv[i, k, 0] = pos[i, 0] + c * lx - sn * ly
        wv[i, k, 1] = pos[i, 1] + sn * lx + c * ly
    edge_planes(wv[i], nv, wn[i], wo[i])


@dual
def world_geometry(pos, ang, local_vertices, shape_nv, shape, wv, wn, wo):
    """World vertices (N, V, 2), outward edge normals (N, V, 2) and offsets (N, V)."""
    for i in prange(pos.shape[0]):
        _world_geometry(i, pos, ang, local_vertices, shape_nv, shape, wv, wn, wo)


# --------------------------------------------------------------------------- contact law

@njit
def contact_law(area, dx, dy, c, vx, vy, m_eff, xi, dt, friction, damping):
    """Force on the receiving body of one contact.

    The normal force derives from U = c S^2 / 2: c S (dy, -dx), with d the chord
    vector oriented so that (dy, -dx) points towards the receiver. (vx, vy) is
    the receiver's velocity relative to the other body at the point where the
    force acts; ``xi`` the tangential spring elongation, m.
    ``friction`` = [mu, k_t] or None; ``damping`` = [zeta] or None.

    Returns (fx, fy, nx, ny, xi_new, normal_energy, tfx, tfy, dfx, dfy): the
    total force, the unit normal pointing towards the receiver, the new
    elongation, c S^2 / 2 (J/m), the tangential spring-slider part (tfx, tfy)
    and the viscous part (dfx, dfy) of the force; the integrator books the work
    of both.
    """
    chord = np.sqrt(dx * dx + dy * dy)
    if chord == 0.0:
        # Crossings that cancel (sum E = sum L): dS/dx = 0, so the potential
        # exerts no force; dividing by the chord would give NaN.
        return 0.0, 0.0, 0.0, 0.0, xi, 0.5 * c * area * area, 0.0, 0.0, 0.0, 0.0
    nx = dy / chord
    ny = -dx / chord
    fn_elastic = c * area * chord
    energy = 0.5 * c * area * area
    vn = vx * nx + vy * ny
    vt = -vx * ny + vy * nx
    fn_visc = 0.0
    ft = 0.0
    ft_visc = 0.0
    xi_new = 0.0
    zeta = 0.0
    if damping is not None:
        zeta = damping[0]
        fn_visc = -2.0 * zeta * chord * np.sqrt(m_eff * c) * vn
    if friction is not None:
        mu = friction[0]
        kt = friction[1]
        xi_trial = xi + vt * dt
        if damping is not None:
            ft_visc = -2.0 * zeta * np.sqrt(m_eff * kt) * vt
        limit = mu * fn_elastic
        ft = -kt * xi_trial + ft_visc
        if abs(ft) > limit:
            # Sliding: the spring holds the Coulomb force, the dashpot is idle.
            ft = limit if ft > 0.0 else -limit
            ft_visc = 0.0
            xi_new = -ft / kt
        else:
            xi_new = xi_trial
    fn = fn_elastic + fn_visc
    fx = fn * nx - ft * ny
    fy = fn * ny + ft * nx
    ft_spring = ft - ft_visc
    dfx = fn_visc * nx - ft_visc * ny
    dfy = fn_visc * ny + ft_visc * nx
    return fx, fy, nx, ny, xi_new, energy, -ft_spring * ny, ft_spring * nx, dfx, dfy


@dual
def pair_forces(pairs, pos, vel, spin, inv_mass, radius, area, shape_nv, shape, wv, wn, wo,
                kn_over_l2, xi, dt, friction, damping, guard_fraction,
                out_force, out_torque, out_point, out_normal, out_overlap, out_chord,
                out_energy, out_tangential, out_damping, out_bad):
    """Contact forces of every candidate pair (i < j); the force acts on j, -force on i.

    ``kn_over_l2`` (P,) is the coefficient c of each pair's potential; out_torque
    (P, 2) holds the torques on i and on j, out_chord (P,) the chord length |d|,
    out_tangential and out_damping (P, 2) the spring-slider and the viscous parts
    of the force on j. Returns the number of pairs whose overlap exceeds
    ``guard_fraction`` of the smaller particle or is degenerate (one polygon
    swallowed by the other); those are flagged in ``out_bad``.
    """
    n_pairs = pairs.shape[0]
    n_bad = 0
    for p in prange(n_pairs):
        i = pairs[p, 0]
        j = pairs[p, 1]
        out_force[p, 0] = 0.0
        out_force[p, 1] = 0.0
        out_torque[p, 0] = 0.0
        out_torque[p, 1] = 0.0
        out_overlap[p] = 0.0
        out_chord[p] = 0.0
        out_energy[p] = 0.0
        out_tangential[p, 0] = 0.0
        out_tangential[p, 1] = 0.0
        out_damping[p, 0] = 0.0
        out_damping[p, 1] = 0.0
        out_bad[p] = 0
        xij = pos[j, 0] - pos[i, 0]
        yij = pos[j, 1] - pos[i, 1]
        rr = radius[i] + radius[j]
        if xij * xij + yij * yij >= rr * rr:
            xi[p] = 0.0
            continue
        si = shape[i]
        sj = shape[j]
        s, _cx, _cy, dx, dy, mx, my, n_cross = polygon_overlap(
            wv[i], shape_nv[si], wn[i], wo[i], wv[j], shape_nv[sj], wn[j], wo[j])
        if s <= 0.0:
            xi[p] = 0.0
            continue
        out_overlap[p] = s
        if n_cross == 0 or s > guard_fraction * min(area[si], area[sj]):
            out_bad[p] = 1
            n_bad += 1
            xi[p] = 0.0
            continue
        rix = mx - pos[i, 0]
        riy = my - pos[i, 1]
        rjx = mx - pos[j, 0]
        rjy = my - pos[j, 1]
        vx = (vel[j, 0] - spin[j] * rjy) - (vel[i, 0] - spin[i] * riy)
        vy = (vel[j, 1] + spin[j] * rjx) - (vel[i, 1] + spin[i] * rix)
        m_eff = 1.0 / (inv_mass[i] + inv_mass[j])
        # P = i, Q = j: the receiver j is Q, whose force is -w' rot(-90)(d).
        fx, fy, nx, ny, xi_new, energy, tfx, tfy, dfx, dfy = contact_law(
            s, -dx, -dy, kn_over_l2[p], vx, vy, m_eff, xi[p], dt, friction, damping)
        xi[p] = xi_new
        out_force[p, 0] = fx
        out_force[p, 1] = fy
        out_torque[p, 0] = -(rix * fy - riy * fx)
        out_torque[p, 1] = rjx * fy - rjy * fx
        out_point[p, 0] = mx
        out_point[p, 1] = my
        out_normal[p, 0] = nx
        out_normal[p, 1] = ny
        out_energy[p] = energy
        out_chord[p] = np.sqrt(dx * dx + dy * dy)
        out_tangential[p, 0] = tfx
        out_tangential[p, 1] = tfy
        out_damping[p, 0] = dfx
        out_damping[p, 1] = dfy
    return n_bad


@dual
def wall_forces(wall_pairs, pos, vel, spin, inv_mass, area, size, shape_nv, shape, wv, wn, wo,
                wall_kind, wall_normal, wall_offset, wall_velocity, wall_vertices, wall_nv,
                wall_planes_n, wall_planes_o, kn, xi, dt, friction, damping,
                guard_fraction, out_force, out_torque, out_point, out_normal, out_overlap,
                out_chord, out_energy, out_tangential, out_damping, out_bad):
    """Forces of walls on particles, for each candidate (particle, wall) pair.

    Line walls are half-planes {x : n . x < offset}; polygon walls are convex
    kinematic bodies. ``friction`` is None or (W, 2): [mu, k_t] of each wall.
    The coefficient of a wall contact is kn / size_i^2.
    """
    n_pairs = wall_pairs.shape[0]
    n_bad = 0
    for p in prange(n_pairs):
        i = wall_pairs[p, 0]
        w = wall_pairs[p, 1]
        out_force[p, 0] = 0.0
        out_force[p, 1] = 0.0
        out_torque[p] = 0.0
        out_overlap[p] = 0.0
        out_chord[p] = 0.0
        out_energy[p] = 0.0
        out_tangential[p, 0] = 0.0
        out_tangential[p, 1] = 0.0
        out_damping[p, 0] = 0.0
        out_damping[p, 1] = 0.0
        out_bad[p] = 0
        si = shape[i]
        if wall_kind[w] == LINE_WALL:
            s, _cx, _cy, dx, dy, mx, my, n_cross = halfplane_overlap(
                wv[i], shape_nv[si], wall_normal[w, 0], wall_normal[w, 1], wall_offset[w])
        else:
            s, _cx, _cy, dx, dy, mx, my, n_cross = polygon_overlap(
                wv[i], shape_nv[si], wn[i], wo[i],
                wall_vertices[w], wall_nv[w], wall_planes_n[w], wall_planes_o[w])
        if s <= 0.0:
            xi[p] = 0.0
            continue
        out_overlap[p] = s
        if n_cross == 0 or s > guard_fraction * area[si]:
            out_bad[p] = 1
            n_bad += 1
            xi[p] = 0.0
            continue
        rx = mx - pos[i, 0]
        ry = my - pos[i, 1]
        vx = vel[i, 0] - spin[i] * ry - wall_velocity[w, 0]
        vy = vel[i, 1] + spin[i] * rx - wall_velocity[w, 1]
        c = kn / (size[i] * size[i])
        # The particle is P; the receiver is P, whose force is +w' rot(-90)(d).
        if friction is None:
            fx, fy, nx, ny, xi_new, energy, tfx, tfy, dfx, dfy = contact_law(
                s, dx, dy, c, vx, vy, 1.0 / inv_mass[i], xi[p], dt, None, damping)
        else:
            fx, fy, nx, ny, xi_new, energy, tfx, tfy, dfx, dfy = contact_law(
                s, dx, dy, c, vx, vy, 1.0 / inv_mass[i], xi[p], dt, friction[w], damping)
        xi[p] = xi_new
        out_force[p, 0] = fx
        out_force[p, 1] = fy
        out_torque[p] = rx * fy - ry * fx
        out_point[p, 0] = mx
        out_point[p, 1] = my
        out_normal[p, 0] = nx
        out_normal[p, 1] = ny
        out_energy[p] = energy
        out_chord[p] = np.sqrt(dx * dx + dy * dy)
        out_tangential[p, 0] = tfx
        out_tangential[p, 1] = tfy
        out_damping[p, 0] = dfx
        out_damping[p, 1] = dfy
    return n_bad


# --------------------------------------------------------------------------- gather and kick

@dual
def gather_kick(dt, csr_start, csr_entry, pair_force, pair_torque, pair_point, pair_damping,
                pair_tangential, wall_start, wall_force, wall_torque, wall_point,
                wall_damping, wall_tangential, pos, mass, inv_mass, inv_inertia, vel, spin,
                force, torque, viscous_force, local_force, friction_force, viscous_loss,
                local_loss, friction_work, gravity, local_damping, external_force,
                external_work):
    """Sum contact forces per particle, add body forces, second half kick.

    ``csr_entry`` holds 2 * pair + side, side 1 when the particle is the pair's j
    (it receives +force). Wall contacts of particle i are rows
    wall_start[i]:wall_start[i + 1]. ``gravity`` is None or (2,) m/s^2 acting on
    the true mass; ``local_damping`` None or [alpha]. The dissipative parts of
    the force are kept in viscous_force / local_force (N, 3), the tangential
    spring-slider part in friction_force (N, 3, or None without friction), for
    the next kick. Returns the number of particles whose velocity is not finite.
    """
    n = vel.shape[0]
    n_bad = 0
    for i in prange(n):
        fx = 0.0
        fy = 0.0
        t = 0.0
        dfx = 0.0
        dfy = 0.0
        dtq = 0.0
        tfx = 0.0
        tfy = 0.0
        ttq = 0.0
        for k in range(csr_start[i], csr_start[i + 1]):
            e = csr_entry[k]
            p = e >> 1
            sign = 1.0 if e & 1 else -1.0
            fx += sign * pair_force[p, 0]
            fy += sign * pair_force[p, 1]
            t += pair_torque[p, e & 1]
            rx = pair_point[p, 0] - pos[i, 0]
            ry = pair_point[p, 1] - pos[i, 1]
            gx = sign * pair_damping[p, 0]
            gy = sign * pair_damping[p, 1]
            dfx += gx
            dfy += gy
            dtq += rx * gy - ry * gx
            if friction_force is not None:
                gx = sign * pair_tangential[p, 0]
                gy = sign * pair_tangential[p, 1]
                tfx += gx
                tfy += gy
                ttq += rx * gy - ry * gx
        for k in range(wall_start[i], wall_start[i + 1]):
            fx += wall_force[k, 0]
            fy += wall_force[k, 1]
            t += wall_torque[k]
            rx = wall_point[k, 0] - pos[i, 0]
            ry = wall_point[k, 1] - pos[i, 1]
            gx = wall_damping[k, 0]
            gy = wall_damping[k, 1]
            dfx += gx
            dfy += gy
            dtq += rx * gy - ry * gx
            if friction_force is not None:
                gx = wall_tangential[k, 0]
                gy = wall_tangential[k, 1]
                tfx += gx
                tfy += gy
                ttq += rx * gy - ry * gx
        if gravity is not None:
            fx += mass[i] * gravity[0]
            fy += mass[i] * gravity[1]
        if external_force is not None:
            fx += external_force[i, 0]
            fy += external_force[i, 1]
            t += external_force[i, 2]
        if local_damping is not None:
            # Cundall's non-viscous damping opposes each velocity component with
            # a fraction of the unbalanced force; it vanishes at equilibrium.
            a = local_damping[0]
            lfx = -a * abs(fx) * np.sign(vel[i, 0])
            lfy = -a * abs(fy) * np.sign(vel[i, 1])
            ltq = -a * abs(t) * np.sign(spin[i])
            local_force[i, 0] = lfx
            local_force[i, 1] = lfy
            local_force[i, 2] = ltq
            fx += lfx
            fy += lfy
            t += ltq
        viscous_force[i, 0] = dfx
        viscous_force[i, 1] = dfy
        viscous_force[i, 2] = dtq
        if friction_force is not None:
            friction_force[i, 0] = tfx
            friction_force[i, 1] = tfy
            friction_force[i, 2] = ttq
        force[i, 0] = fx
        force[i, 1] = fy
        torque[i] = t
        _kick(i, 0.5 * dt, vel, spin, force, torque, inv_mass, inv_inertia, viscous_force,
              local_force, friction_force, viscous_loss, local_loss, friction_work,
              external_force, external_work)
        if not (np.isfinite(vel[i, 0]) and np.isfinite(vel[i, 1]) and np.isfinite(spin[i])):
            n_bad += 1
    return n_bad


@njit
def reduce_wall_loads(wall_pairs, wall_force, n_walls, out_force):
    """Force (W, 2) that each wall receives; serial in pair order, so deterministic."""
    for w in range(n_walls):
        out_force[w, 0] = 0.0
        out_force[w, 1] = 0.0
    for p in range(wall_pairs.shape[0]):
        w = wall_pairs[p, 1]
        out_force[w, 0] -= wall_force[p, 0]
        out_force[w, 1] -= wall_force[p, 1]


# --------------------------------------------------------------------------- stiffness

@njit
def _add_contact_stiffness(out, i, weight, rx, ry, nx, ny, kn, kt, k_rock):
    """Add one contact's stiffness, seen by body i at lever arm r, to out[i].

    out[i] holds the upper triangle (xx, xy, xw, yy, yw, ww) of a symmetric
    3 x 3 matrix over (x, y, rotation).
    """
    tx = -ny
    ty = nx
    an = rx * ny - ry * nx
    at = rx * ty - ry * tx
    out[i, 0] += weight * (kn * nx * nx + kt * tx * tx)
    out[i, 1] += weight * (kn * nx * ny + kt * tx * ty)
    out[i, 2] += weight * (kn * nx * an + kt * tx * at)
    out[i, 3] += weight * (kn * ny * ny + kt * ty * ty)
    out[i, 4] += weight * (kn * ny * an + kt * ty * at)
    out[i, 5] += weight * (kn * an * an + kt * at * at + k_rock)


@njit
def _normal_stiffness(chord, c):
    """(normal, rocking) stiffness bounds of a contact of chord length |d|.

    Along the normal U = c S^2 / 2 has U'' = c |d|^2 for a face contact and
    1.5 c |d|^2 for a vertex contact; turning a face contact of chord |d| about
    its middle moves the line of action, a rocking stiffness c |d|^4 / 12.
    """
    d2 = chord * chord
    return 1.5 * c * d2, c * d2 * d2 / 12.0


@njit
def network_stiffness(pairs, pair_c, pair_chord, pair_point, pair_normal, wall_pairs,
                      wall_chord, wall_point, wall_normal, pos, size, kn, kt, out):
    """Per-particle stiffness matrices (N, 6) of the current contact network.

    For the linearised network M u'' = -K u, with K the sum over contacts of
    k b b^T, (a + b)^2 <= 2 a^2 + 2 b^2 splits a pair's term over its two
    bodies, so lambda_max(M^-1 K) <= max_i lambda_max(M_i^-1 A_i) with A_i the
    sum of 2 k g g^T over i's particle contacts and k g g^T over its wall
    contacts (g: the contact direction and lever arm seen by i). Contacts are
    those with a chord (> 0); ``kt`` is the tangential stiffness (0 without
    friction), counted for each. Visited in pair order: deterministic.
    """
    out[:] = 0.0
    for p in range(pairs.shape[0]):
        if pair_chord[p] <= 0.0:
            continue
        k_n, k_rock = _normal_stiffness(pair_chord[p], pair_c[p])
        for side in range(2):
            i = pairs[p, side]
            _add_contact_stiffness(out, i, 2.0, pair_point[p, 0] - pos[i, 0],
                                   pair_point[p, 1] - pos[i, 1], pair_normal[p, 0],
                                   pair_normal[p, 1], k_n, kt, k_rock)
    for p in range(wall_pairs.shape[0]):
        if wall_chord[p] <= 0.0:
            continue
        i = wall_pairs[p, 0]
        k_n, k_rock = _normal_stiffness(wall_chord[p], kn / (size[i] * size[i]))
        _add_contact_stiffness(out, i, 1.0, wall_point[p, 0] - pos[i, 0],
                               wall_point[p, 1] - pos[i, 1], wall_normal[p, 0],
                               wall_normal[p, 1], k_n, kt, k_rock)


@njit
def largest_scaled_eigenvalues(a, inv_mass, inv_inertia, out):
    """Largest eigenvalue (N,) of M_i^-1/2 A_i M_i^-1/2, A_i the rows (N, 6) of
    ``network_stiffness`` (upper triangle xx, xy, x-theta, yy, y-theta, theta-theta).

    Cyclic Jacobi rotations on each 3 x 3 matrix, a fixed number of sweeps (quadratic
    convergence: 3 x 3 matrices are diagonal to rounding after 4-5): +, -, x, / and
    sqrt only, so that the result is the same bits on every IEEE machine, where
    LAPACK's ``eigvalsh`` picks kernels by the CPU (an AVX2 and an AVX-512 machine gave
    time steps differing in the last bits, and trajectories with them).
    """
    m = np.empty((3, 3))
    for i in range(a.shape[0]):
        sm, sr = np.sqrt(inv_mass[i]), np.sqrt(inv_inertia[i])
        scale = (sm, sm, sr)
        m[0, 0], m[0, 1], m[0, 2] = a[i, 0], a[i, 1], a[i, 2]
        m[1, 1], m[1, 2], m[2, 2] = a[i, 3], a[i, 4], a[i, 5]
        for r in range(3):
            for c in range(r, 3):
                m[r, c] *= scale[r] * scale[c]
                m[c, r] = m[r, c]
        for _ in range(8):
            for p, q in ((0, 1), (0, 2), (1, 2)):
                apq = m[p, q]
                if apq == 0.0:
                    continue
                theta = (m[q, q] - m[p, p]) / (2.0 * apq)
                if abs(theta) > 1e150:           # theta^2 would overflow: t ~ 1 / (2 theta)
                    t = 0.5 / theta
                else:
                    t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
                    if theta < 0.0:
                        t = -t
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                m[p, p] -= t * apq
                m[q, q] += t * apq
                m[p, q] = m[q, p] = 0.0
                r = 3 - p - q
                arp, arq = m[r, p], m[r, q]
                m[r, p] = m[p, r] = c * arp - s * arq
                m[r, q] = m[q, r] = s * arp + c * arq
        out[i] = max(m[0, 0], m[1, 1], m[2, 2])


# --------------------------------------------------------------------------- neighbour search

@njit
def bin_particles(pos, x0, y0, cell, nx, ny):
    """Counting sort of particles into a uniform grid; returns (cell_start, cell_members)."""
    n = pos.shape[0]
    ncell = nx * ny
    cell_of = np.empty(n, dtype=np.int64)
    counts = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        cx = min(max(int((pos[i, 0] - x0) / cell), 0), nx - 1)
        cy = min(max(int((pos[i, 1] - y0) / cell), 0), ny - 1)
        c = cy * nx + cx
        cell_of[i] = c
        counts[c + 1] += 1
    for c in range(ncell):
        counts[c + 1] += counts[c]
    fill = counts[:-1].copy()
    members = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cell_of[i]
        members[fill[c]] = i
        fill[c] += 1
    return counts, members


@dual
def _scan_neighbours(pos, radius, skin, x0, y0, cell, nx, ny, cell_start, members,
                     counts, offsets, out_pairs, fill):
    n = pos.shape[0]
    for i in prange(n):
        cx = min(max(int((pos[i, 0] - x0) / cell), 0), nx - 1)
        cy = min(max(int((pos[i, 1] - y0) / cell), 0), ny - 1)
        k = 0
        base = offsets[i] if fill else 0
        for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
            for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
                c = gy * nx + gx
                for m in range(cell_start[c], cell_start[c + 1]):
                    j = members[m]
                    if j <= i:
                        continue
                    dx = pos[j, 0] - pos[i, 0]
                    dy = pos[j, 1] - pos[i, 1]
                    r = radius[i] + radius[j] + skin
                    if dx * dx + dy * dy < r * r:
                        if fill:
                            out_pairs[base + k, 0] = i
                            out_pairs[base + k, 1] = j
                        k += 1
        if fill:
            # insertion sort of this particle's partners: pairs end up sorted by (i, j)
            for a in range(base + 1, base + k):
                v = out_pairs[a, 1]
                b = a - 1
                while b >= base and out_pairs[b, 1] > v:
                    out_pairs[b + 1, 1] = out_pairs[b, 1]
                    b -= 1
                out_pairs[b + 1, 1] = v
        else:
            counts[i] = k


def verlet_pairs(pos, radius, skin, x0, y0, cell, nx, ny, parallel=True):
    """Candidate pairs (P, 2), i < j, with centroid distance < r_i + r_j + skin, sorted.

    Two passes over the grid (count, then fill at prefix-sum offsets) give exact
    storage and an order that does not depend on the thread count.
    """
    n = pos.shape[0]
    scan = _scan_neighbours.parallel if parallel else _scan_neighbours.serial
    cell_start, members = bin_particles(pos, x0, y0, cell, nx, ny)
    counts = np.zeros(n, dtype=np.int64)
    offsets = np.zeros(n + 1, dtype=np.int64)
    dummy = np.empty((0, 2), dtype=np.int64)
    scan(pos, radius, skin, x0, y0, cell, nx, ny, cell_start, members, counts, offsets, dummy,
         False)
    np.cumsum(counts, out=offsets[1:])
    pairs = np.empty((offsets[n], 2), dtype=np.int64)
    scan(pos, radius, skin, x0, y0, cell, nx, ny, cell_start, members, counts, offsets, pairs,
         True)
    return pairs


@njit
def particle_pair_csr(pairs, n):
    """Per-particle list of pair entries (2 * pair + side) in pair order."""
    start = np.zeros(n + 1, dtype=np.int64)
    for p in range(pairs.shape[0]):
        start[pairs[p, 0] + 1] += 1
        start[pairs[p, 1] + 1] += 1
    for i in range(n):
        start[i + 1] += start[i]
    fill = start[:-1].copy()
    entry = np.empty(2 * pairs.shape[0], dtype=np.int64)
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        entry[fill[i]] = 2 * p
        fill[i] += 1
        entry[fill[j]] = 2 * p + 1
        fill[j] += 1
    return start, entry


@njit
def wall_candidates(pos, radius, skin, wall_kind, wall_normal, wall_offset, wall_center,
                    wall_radius):
    """(particle, wall) pairs sorted by particle, and per-particle start offsets."""
    n = pos.shape[0]
    nw = wall_kind.shape[0]
    start = np.zeros(n + 1, dtype=np.int64)
    count = 0
    for i in range(n):
        for w in range(nw):
            if _near_wall(i, w, pos, radius, skin, wall_kind, wall_normal, wall_offset,
                          wall_center, wall_radius):
                count += 1
    out = np.empty((count, 2), dtype=np.int64)
    k = 0
    for i in range(n):
        start[i] = k
        for w in range(nw):
            if _near_wall(i, w, pos, radius, skin, wall_kind, wall_normal, wall_offset,
                          wall_center, wall_radius):
                out[k, 0] = i
                out[k, 1] = w
                k += 1
    start[n] = k
    return out, start


@njit
def _near_wall(i, w, pos, radius, skin, wall_kind, wall_normal, wall_offset, wall_center,
               wall_radius):
    if wall_kind[w] == LINE_WALL:
        d = wall_normal[w, 0] * pos[i, 0] + wall_normal[w, 1] * pos[i, 1] - wall_offset[w]
        return d < radius[i] + skin
    dx = pos[i, 0] - wall_center[w, 0]
    dy = pos[i, 1] - wall_center[w, 1]
    r = radius[i] + wall_radius[w] + skin
    return dx * dx + dy * dy < r * r


@dual
def carry_history(old_keys, old_xi, new_keys, new_xi):
    """Copy tangential history from old to new pairs with equal keys (both sorted)."""
    n_old = old_keys.shape[0]
    for p in prange(new_keys.shape[0]):
        k = np.searchsorted(old_keys, new_keys[p])
        if k < n_old and old_keys[k] == new_keys[p]:
            new_xi[p] = old_xi[k]
        else:
            new_xi[p] = 0.0


def carry(old_keys, old_xi, new_keys, new_xi, parallel=True):
    """``carry_history`` in its parallel or its serial variant (the neighbour scan's choice)."""
    kernel = carry_history.parallel if parallel else carry_history.serial
    kernel(old_keys, old_xi, new_keys, new_xi)


# --------------------------------------------------------------------------- membrane

@njit
def membrane_chain(wv, shape_nv, shape, y0, y1, n_bins, side):
    """Outermost vertex of the specimen in each of n_bins horizontal bins.

    ``side`` is +1 for the right boundary (largest x), -1 for the left. Returns
    (particle (n_bins,), vertex (n_bins,)), -1 for an empty bin; ties go to the
    lower particle id, so the chain is deterministic.
    """
    owner = -np.ones(n_bins, dtype=np.int64)
    vert = -np.ones(n_bins, dtype=np.int64)
    best = np.full(n_bins, -np.inf)
    h = (y1 - y0) / n_bins
    for i in range(wv.shape[0]):
        for k in range(shape_nv[shape[i]]):
            b = int((wv[i, k, 1] - y0) / h)
            if b < 0 or b >= n_bins:
                continue
            x = side * wv[i, k, 0]
            if x > best[b]:
                best[b] = x
                owner[b] = i
                vert[b] = k
    return owner, vert


@njit
def membrane_polyline(owner, vert, wv, y_bottom, y_top):
    """Points (px, py) and owners pid of the membrane polyline, from platen to platen.

    The polyline starts on the bottom platen below the first chain vertex and
    ends on the top platen above the last; platen ends have owner -1.
    """
    m = 0
    for b in range(owner.shape[0]):
        if owner[b] >= 0:
            m += 1
    px = np.empty(m + 2)
    py = np.empty(m + 2)
    pid = -np.ones(m + 2, dtype=np.int64)
    if m == 0:
        return px[:0], py[:0], pid[:0]
    k = 1
    for b in range(owner.shape[0]):
        i = owner[b]
        if i >= 0:
            px[k] = wv[i, vert[b], 0]
            py[k] = wv[i, vert[b], 1]
            pid[k] = i
            k += 1
    px[0] = px[1]
    py[0] = y_bottom
    px[m + 1] = px[m]
    py[m + 1] = y_top
    return px, py, pid


@njit
def membrane_loads(owner, vert, wv, pos, pressure, side, y_bottom, y_top, out):
    """Pressure on the membrane polyline, as point loads at its vertices.

    A segment a-b carries pressure * |b - a| along its inward normal, half at
    each end. An end strip (from a platen to the first or last chain vertex)
    carries its whole load at its vertex: the platen end acts on no particle,
    and a load left there would leave the two sides' loads unbalanced (a net
    sideways force of ~1 % of the lateral load at 200 pentagons) and the
    specimen short of the pressure. ``side`` is +1 on the right, -1 on the left.
    Adds (fx, fy, torque) to ``out`` (N, 3) and returns the load's total x
    component (N/m).
    """
    px, py, pid = membrane_polyline(owner, vert, wv, y_bottom, y_top)
    total = 0.0
    for s in range(px.shape[0] - 1):
        tx = px[s + 1] - px[s]
        ty = py[s + 1] - py[s]
        # inward normal times length: rot(+90) of the upward tangent on the right side
        fx = -side * ty * pressure
        fy = side * tx * pressure
        total += fx
        for e in range(2):
            q = s + e
            if pid[q] < 0:          # a platen end: its half goes to the strip's vertex
                q = s + 1 - e
            i = pid[q]
            if i < 0:
                continue
            hx = 0.5 * fx
            hy = 0.5 * fy
            out[i, 0] += hx
            out[i, 1] += hy
            out[i, 2] += (px[q] - pos[i, 0]) * hy - (py[q] - pos[i, 1]) * hx
    return total
