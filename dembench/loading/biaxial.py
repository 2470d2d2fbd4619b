"""Biaxial compression at constant lateral stress between rigid platens.

The platens are line walls driven towards each other at a constant nominal axial
strain rate; they cannot move sideways, so with platen friction they pin the
specimen's ends, which forces the X-shaped band pattern the paper reports. The
lateral stress sigma3 is applied by a flexible boundary (``MembranePressure``:
pressure on the outline through the outermost vertices, which follows the
bulging specimen), or, as a baseline, by rigid servo-controlled side walls.
"""

from __future__ import annotations

import numpy as np

from ..checks import check_range
from ..engine import (ContactDamping, ContactFriction, ContactLaw, LineWall, LocalDamping,
                      MembranePressure, Ramp, Scene, Simulation, WallServo, WallVelocity)
from ..frame import Frame
from ..geometry import signed_area
from ..presets import LOADING, MATERIAL
from ..specimen import Specimen


class BiaxialTest:
    """A specimen between platens, confined at sigma3 and compressed axially.

    The defaults are the main job's settings (``dembench.presets``: the accuracy study's
    ``fast`` preset, inside the noise of its converged reference on every quantity it
    measures at a third of the cost of the settings before it; docs/accuracy_cost.md), so
    ``BiaxialTest(specimen)`` runs the test ``experiments/biaxial.py`` runs. Its contact
    stiffness is the specimen's; the preset's k_n / sigma3 = 3e4 needs a specimen
    consolidated at k_n = 3e9 Pa (data/specimen_1500_delta0_kn3e9.nc).

    Parameters
    ----------
    specimen : Specimen, consolidated (its box gives the platen positions)
    sigma3 : lateral (confining) stress, Pa, > 0
    strain_rate : nominal axial strain rate, 1/s, > 0. Default (with ``inertial_number``
        None too): the presets' inertial number at ``sigma3`` and ``density_scaling``
        (``presets.LOADING.strain_rate_at``): 1.25 at 100 kPa and scaling 100, which gives
        I = 2e-3 on the shipped specimen, x sqrt(sigma3 / 100 kPa x 100 / density_scaling)
        otherwise
    inertial_number : I = strain_rate * d_mean * sqrt(rho_scaled / sigma3), instead of
        ``strain_rate`` (give one of them); must stay <= 0.1 (quasi-static needs <= 1e-3
        without density scaling)
    friction : particle-particle friction coefficient (default 0.577, tan 30 deg)
    platen_friction : particle-platen friction (default 0.176, tan 10 deg)
    normal_stiffness : k_n, Pa (default: the specimen's)
    stiffness_ratio : k_t / k_n
    restitution : contact damping while shearing (None: no viscous damping). 0.2: a
        quasi-static test wants the elastic waves of the platen start and of contact
        rearrangements damped within a few contact periods (zeta = 0.46), which e = 0.5
        (zeta = 0.22) does not; the price, a critical step 0.64 x the undamped one (0.81
        at e = 0.5), is counted in the time step.
    local_damping : Cundall damping coefficient (None: none)
    lateral : "membrane" (flexible) or "walls" (rigid servo walls, a baseline)
    density_scaling : >= 1, scales inertia (reported with the inertial number); 100 by
        default, which the study found inside the noise of its reference (I = 2e-3)
    safety_factor : time step / critical time step. The critical step counts the
        specimen's contact network and the dashpots (0.53 of a lone undamped contact's
        for the shipped specimen at e = 0.2); 0.7, the longest step the study recommends,
        halves the steps of the 0.35 used before 2026-12-16 and moves nothing beyond the
        run-to-run scatter (docs/accuracy_cost.md, "The time step is cheap accuracy").
    ramp_strain : axial strain over which the platen speed rises linearly from
        zero, >= 0; a sudden start sends a stress wave through the specimen
    perturbation : root-mean-square of random initial particle velocities, as a
        fraction of the platen speed, in [0, 0.1] (0: none). A replicate of a run: the
        test is chaotic, so velocities this small make it diverge from the
        unperturbed one without changing what it measures, and the spread of such
        replicates is the run-to-run noise of one specimen.
    perturbation_seed : seed of those velocities (numpy's default_rng), >= 0
    """

    def __init__(self, specimen: Specimen, sigma3: float = LOADING.sigma3,
                 strain_rate: float | None = None, inertial_number: float | None = None,
                 friction: float = MATERIAL.friction,
                 platen_friction: float = MATERIAL.platen_friction,
                 normal_stiffness: float | None = None,
                 stiffness_ratio: float = MATERIAL.stiffness_ratio,
                 restitution: float | None = MATERIAL.restitution,
                 local_damping: float | None = None, lateral: str = LOADING.lateral,
                 density_scaling: float = LOADING.density_scaling,
                 safety_factor: float = LOADING.safety_factor, parallel: bool | None = None,
                 ramp_strain: float = LOADING.ramp_strain,
                 perturbation: float = LOADING.perturbation, perturbation_seed: int = 0):
        self.specimen = specimen
        perturbation = check_range("perturbation", perturbation, 0.0, 0.1)
        perturbation_seed = check_range("perturbation_seed", perturbation_seed, 0, integer=True)
        self.ramp_strain = check_range("ramp_strain", ramp_strain, 0.0)
        self.sigma3 = check_range("sigma3", sigma3, 0.0, low_open=True)
        friction = check_range("friction", friction, 0.0)
        platen_friction = check_range("platen_friction", platen_friction, 0.0)
        if lateral not in ("membrane", "walls"):
            raise ValueError(f"lateral = {lateral!r}: allowed values 'membrane', 'walls'")
        self.lateral = lateral
        density_scaling = check_range("density_scaling", density_scaling, 1.0)
        rho = float(np.mean(specimen.density)) * density_scaling
        d = specimen.mean_size
        if strain_rate is not None and inertial_number is not None:
            raise ValueError(f"strain_rate = {strain_rate!r} and inertial_number = "
                             f"{inertial_number!r}: give one of them (or neither: the "
                             f"presets' inertial number, strain rate "
                             f"{LOADING.axial_strain_rate} 1/s at {LOADING.sigma3:g} Pa and "
                             f"density scaling {LOADING.density_scaling:g})")
        if inertial_number is not None:
            check_range("inertial_number", inertial_number, 0.0, 0.1, low_open=True)
            strain_rate = inertial_number / (d * np.sqrt(rho / self.sigma3))
        elif strain_rate is None:
            strain_rate = LOADING.strain_rate_at(self.sigma3, density_scaling)
        self.strain_rate = check_range("strain_rate", strain_rate, 0.0, low_open=True)
        self.inertial_number = self.strain_rate * d * np.sqrt(rho / self.sigma3)
        if self.inertial_number > 0.1:
            raise ValueError(
                f"strain_rate = {strain_rate:.4g} 1/s gives inertial number "
                f"{self.inertial_number:.3g}; allowed range: inertial number <= 0.1 "
                f"(strain_rate <= {0.1 / (d * np.sqrt(rho / self.sigma3)):.4g} 1/s)")
        kn = specimen.attrs.get("normal_stiffness", 1e9) if normal_stiffness is None \
            else normal_stiffness
        kn = check_range("normal_stiffness", kn, 0.0, low_open=True)
        x0, y0, x1, y1 = specimen.box
        self.height0 = y1 - y0
        self.width0 = x1 - x0
        v = 0.5 * self.strain_rate * self.height0
        self.platen_speed = v
        walls = [LineWall((0.0, y0), (0.0, 1.0), platen_friction, "bottom"),
                 LineWall((0.0, y1), (0.0, -1.0), platen_friction, "top")]
        # the platens start at rest; their ramp is set once the time step is known
        effects = [ContactFriction(friction, stiffness_ratio, wall_coefficient=platen_friction),
                   WallVelocity("bottom", (0.0, v), Ramp(0.0, 1.0, 0)),
                   WallVelocity("top", (0.0, -v), Ramp(0.0, 1.0, 0))]
        if restitution is not None:
            effects.append(ContactDamping(restitution))
        if local_damping is not None:
            effects.append(LocalDamping(local_damping))
        if lateral == "membrane":
            effects.append(MembranePressure(self.sigma3, "bottom", "top"))
        else:
            walls += [LineWall((x1, 0.0), (-1.0, 0.0), 0.0, "right"),
                      LineWall((x0, 0.0), (1.0, 0.0), 0.0, "left")]
            f = self.sigma3 * self.height0
            speed = 1e-3 * self.strain_rate * self.width0 + 1e-12
            effects += [WallServo(name, f, 10.0 * speed / f, 10.0 * speed)
                        for name in ("right", "left")]
        scene = Scene(specimen.particles(), ContactLaw(kn), walls, effects)
        self.sim = Simulation(scene, safety_factor=safety_factor, density_scaling=density_scaling,
                              parallel=parallel)
        if perturbation:
            rng = np.random.default_rng(perturbation_seed)
            self.sim.state.velocities += perturbation * v * rng.standard_normal((specimen.n, 2))
        self._set_ramp()
        self.solid_area = specimen.solid_area
        self.area0 = self.specimen_area()
        self.initial_angles = specimen.angles.copy()

    # ------------------------------------------------------------------ geometry

    @property
    def height(self) -> float:
        p = self.sim.walls.point
        return float(p[1, 1] - p[0, 1])

    @property
    def axial_strain(self) -> float:
        """(H0 - H) / H0, compression positive."""
        return (self.height0 - self.height) / self.height0

    def outline(self) -> np.ndarray:
        """(M, 2) counter-clockwise outline of the specimen, m."""
        if self.lateral == "membrane":
            return self.sim.effect(MembranePressure).outline(self.sim)
        p = self.sim.walls.point
        x0, x1, y0, y1 = p[3, 0], p[2, 0], p[0, 1], p[1, 1]
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])

    def specimen_area(self) -> float:
        """Area inside ``outline()``, m^2."""
        return signed_area(self.outline())

    def boundary_stresses(self):
        """(sigma1, sigma3) from the boundary loads, Pa, compression positive.

        sigma1 = mean platen force / mean width (area / height); sigma3 = lateral
        load (membrane or side walls) / height.
        """
        sim = self.sim
        h = self.height
        width = self.specimen_area() / h
        f_axial = 0.5 * (sim.wall_force("bottom")[1] * -1.0 + sim.wall_force("top")[1])
        if self.lateral == "membrane":
            load = sim.effect(MembranePressure).load
            f_lat = 0.5 * (load[1] - load[0])
        else:
            f_lat = 0.5 * (sim.wall_force("right")[0] - sim.wall_force("left")[0])
        return f_axial / width, f_lat / h

    def love_weber_stress(self) -> np.ndarray:
        """Average stress (2, 2) in the specimen from all contact forces, Pa, compression +.

        sigma = -(1/A) sum_p sum_c (x_c - x_p) (x) f_c over every force f_c on
        particle p at x_c: particle pairs reduce to f (x) l with l the branch
        vector; platen contacts and membrane loads enter with the lever from the
        particle's centroid. In static equilibrium this equals the boundary
        stress exactly (virial theorem); the difference measures inertia.
        """
        sim = self.sim
        c = sim.contacts()
        pos = sim.state.positions
        pair = c["contact_j"] >= 0
        i, j = c["contact_i"][pair], c["contact_j"][pair]
        s = np.einsum("ci,cj->ij", c["contact_force"][pair], pos[j] - pos[i])
        wall = ~pair
        # contact_force is exerted by the particle on the wall: the particle gets -f
        iw = c["contact_i"][wall]
        s += np.einsum("ci,cj->ij", c["contact_force"][wall], c["contact_point"][wall] - pos[iw])
        if self.lateral == "membrane":
            pts, f, ids = sim.effect(MembranePressure).point_loads(sim)
            s -= np.einsum("ci,cj->ij", f, pts - pos[ids])
        return s / self.specimen_area()

    def boundary_stress_tensor(self) -> np.ndarray:
        """Average stress (2, 2) from the boundary loads alone, Pa, compression +.

        sigma = (1/A) sum_b x_b (x) f_b over the forces f_b that the particles
        exert on the platens and the membrane, at their points x_b (the virial of
        the boundary). Unlike sigma1 = platen force / width, it includes the
        vertical share carried by an inclined (bulging) membrane.
        """
        sim = self.sim
        c = sim.contacts()
        wall = c["contact_j"] < 0
        s = np.einsum("ci,cj->ij", c["contact_force"][wall], c["contact_point"][wall])
        s = 0.5 * (s + s.T) / self.specimen_area()
        membrane = self.membrane_stress_tensor()
        return s if membrane is None else s + membrane

    def membrane_stress_tensor(self) -> np.ndarray | None:
        """Average stress (2, 2) from the membrane loads alone, Pa, compression +; None with walls.

        Its xx component is the confinement the membrane holds: sigma3 for any
        outline closed by horizontal platens (the pressure's virial is p times
        the enclosed area), up to the discretisation of the loads.
        """
        if self.lateral != "membrane":
            return None
        pts, f, _ = self.sim.effect(MembranePressure).point_loads(self.sim)
        s = -np.einsum("ci,cj->ij", f, pts)
        return 0.5 * (s + s.T) / self.specimen_area()

    # ------------------------------------------------------------------ frames

    def static(self) -> dict:
        s = self.specimen
        return dict(shape_index=s.shape_index, local_vertices=s.shapes.local_vertices,
                    n_vertices=s.shapes.n_vertices, shape_area=s.shapes.area,
                    density=s.density, initial_position=s.positions,
                    initial_angle=s.angles)

    def frame(self) -> Frame:
        """The current state with its contacts, outline and the loading's measures (copies)."""
        sim = self.sim
        area = self.specimen_area()
        s1, s3 = self.boundary_stresses()
        st = sim.state
        return Frame(step=sim.step, time=sim.time, positions=st.positions.copy(),
                     angles=st.angles.copy(), velocities=st.velocities.copy(),
                     spins=st.spins.copy(), **sim.contacts(), boundary=self.outline(),
                     axial_strain=self.axial_strain,
                     volumetric_strain=(self.area0 - area) / self.area0, specimen_area=area,
                     sigma1_boundary=s1, sigma3_boundary=s3,
                     love_weber_stress=self.love_weber_stress(),
                     boundary_stress=self.boundary_stress_tensor(),
                     membrane_stress=self.membrane_stress_tensor(),
                     inertial_number=self.inertial_number, energy=sim.energy())

    def steps_for_strain(self, axial_strain: float) -> int:
        """Steps from now until the platens have compressed the specimen to ``axial_strain``."""
        target = check_range("axial_strain", axial_strain, 0.0, 0.9, low_open=True)
        delta = 2.0 * self.platen_speed * self.sim.dt / self.height0  # strain per step
        if delta == 0.0:
            raise ValueError("steps_for_strain: the platens do not move")
        r = self.ramp_steps
        if r > 0 and target <= 0.5 * delta * r:
            n = np.sqrt(2.0 * target * r / delta)      # strain = delta n^2 / (2 r) on the ramp
        else:
            n = target / delta + 0.5 * r
        return max(0, int(np.ceil(n)) - self.sim.step)

    RAMP_BLOCK = 100

    def _set_ramp(self):
        self.ramp_steps = int(np.ceil(2.0 * self.ramp_strain / (self.strain_rate * self.sim.dt)))
        for name in ("bottom", "top"):
            self.sim.effect(WallVelocity, name).set_scale(self.ramp(), self.sim)

    def set_time_step(self, dt: float):
        """Use the time step ``dt`` (s); the platen ramp keeps its strain (``ramp_strain``)."""
        if self.sim.step:
            raise ValueError("BiaxialTest.set_time_step: only before the first step")
        self.sim.set_time_step(dt)
        self._set_ramp()

    def save_checkpoint(self, path):
        """The simulation's checkpoint (``dembench.io.checkpoint``); a test is rebuilt from
        its specimen and configuration, and its simulation from this file."""
        self.sim.save_checkpoint(path)

    def ramp(self) -> Ramp:
        """Platen speed / full speed: a ramp held constant over blocks of RAMP_BLOCK steps."""
        return Ramp(0.0, 1.0, self.ramp_steps, self.RAMP_BLOCK)

    def run(self, n_steps: int, triggers=(), **kw):
        """Advance ``n_steps`` (see Simulation.run); the platens ramp up first."""
        return self.sim.run(n_steps, triggers=triggers, **kw)
