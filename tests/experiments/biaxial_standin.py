"""Frames with the layout of ``dembench.loading.BiaxialTest.frame()``, from a plain Simulation.

The io tests use it for frames to write and read back (what they test is the
file layout, not the loading): a small lattice of pentagons between two line
platens, the top one moving down at a constant speed, with the engine's
MembranePressure as the lateral boundary. ``frame()`` returns a
:class:`dembench.frame.Frame` and ``static()`` the static dict, as the real test does. It has no checkpoint path of its own: the experiment
tests run the real BiaxialTest (tests/experiments/conftest.py).
"""

from __future__ import annotations

import numpy as np

from dembench.engine import (ContactFriction, ContactLaw, LineWall, LocalDamping,
                             MembranePressure, Scene, Simulation, WallVelocity)
from dembench.frame import Frame
from dembench.geometry import signed_area
from dembench.packing import lattice_box


ASPECT, SPREAD = 1.3, 0.1


class StandinBiaxialTest:
    def __init__(self, sim: Simulation, sigma3: float, strain_rate: float, height0: float,
                 area0: float, initial_position, initial_angle):
        self.sim = sim
        self.sigma3 = float(sigma3)
        self.strain_rate = float(strain_rate)
        self.height0 = float(height0)
        self.area0 = float(area0)
        self.initial_position = np.asarray(initial_position, dtype=np.float64)
        self.initial_angle = np.asarray(initial_angle, dtype=np.float64)

    @classmethod
    def build(cls, n_particles=30, sigma3=1e5, strain_rate=1.0, size=1e-3, normal_stiffness=1e8,
              friction=0.5, seed=0, width=None, density=2650.0, dt=None, density_scaling=1.0):
        particles, walls = lattice_box(n_particles, size, spacing=0.99, width=width, seed=seed,
                                       aspect_ratio=ASPECT, size_spread=SPREAD, density=density)
        bottom = walls[0]
        ymax = float(particles.positions[:, 1].max() + particles.shapes.circumradius.max())
        top = LineWall((0.0, ymax), (0.0, -1.0), name="top")
        height0 = ymax - float(bottom.point[1])
        effects = [ContactFriction(friction), LocalDamping(0.3),
                   MembranePressure(sigma3, update_every=5),
                   WallVelocity("top", (0.0, -strain_rate * height0))]
        scene = Scene(particles, ContactLaw(normal_stiffness), [bottom, top], effects)
        sim = Simulation(scene, dt=dt, density_scaling=density_scaling)
        test = cls(sim, sigma3, strain_rate, height0, 0.0, particles.positions, particles.angles)
        test.area0 = test._area()
        return test

    # ------------------------------------------------------------------ contract

    def _area(self):
        return abs(signed_area(self.sim.effect(MembranePressure).outline(self.sim)))

    def run(self, n_steps, triggers=(), **kw):
        self.sim.run(n_steps, triggers=triggers, **kw)
        return self

    def static(self):
        b = self.sim.bodies
        return dict(shape_index=b.shape.copy(), local_vertices=b.local_vertices.copy(),
                    n_vertices=b.shape_nv.copy(), shape_area=b.area.copy(),
                    density=self.sim.scene.particles.density.copy(),
                    initial_position=self.initial_position.copy(),
                    initial_angle=self.initial_angle.copy())

    def frame(self) -> Frame:
        s = self.sim
        st = s.state
        area = self._area()
        height = s.walls.point[1, 1] - s.walls.point[0, 1]
        width = area / height
        d = float(np.mean(s.bodies.size))
        rho = float(np.mean(s.scene.particles.density))
        return Frame(step=s.step, time=s.time, positions=st.positions.copy(),
                     angles=st.angles.copy(), velocities=st.velocities.copy(),
                     spins=st.spins.copy(), **s.contacts(),
                     boundary=s.effect(MembranePressure).outline(s),
                     axial_strain=(self.height0 - height) / self.height0,
                     volumetric_strain=(self.area0 - area) / self.area0, specimen_area=area,
                     sigma1_boundary=float(s.wall_force("top")[1]) / width,
                     sigma3_boundary=self.sigma3,
                     inertial_number=self.strain_rate * d * np.sqrt(rho / self.sigma3),
                     energy=s.energy())
