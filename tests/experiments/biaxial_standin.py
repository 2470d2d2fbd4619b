"""A stand-in with the interface of ``dembench.loading.BiaxialTest``, built on a plain Simulation.

Used by the io, measure and experiment tests so they do not depend on the real
loading protocol: a small lattice of pentagons between two line platens, the top
one moving down at a constant speed, with the engine's MembranePressure as the
lateral boundary. ``frame()`` / ``static()`` return the dicts of the contract.
"""

from __future__ import annotations

import json
import os

import numpy as np

from dembench.engine import (ContactFriction, ContactLaw, LineWall, LocalDamping,
                             MembranePressure, Scene, Simulation, WallVelocity)
from dembench.packing import lattice_box, pentagon_shapes


ASPECT, SPREAD = 1.3, 0.1


def standin_shapes(size, seed):
    """The shape table ``build`` uses (lattice_box draws it first from default_rng(seed))."""
    return pentagon_shapes(16, size, SPREAD, ASPECT, np.random.default_rng(seed))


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
        b = self.sim.effect(MembranePressure).outline(self.sim)
        x, y = b[:, 0], b[:, 1]
        return 0.5 * abs(float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)))

    def run(self, n_steps, triggers=(), **kw):
        self.sim.run(n_steps, triggers=triggers, **kw)
        return self

    def static(self):
        s = self.sim
        return dict(shape_index=s.shape.copy(), local_vertices=s.local_vertices.copy(),
                    n_vertices=s.shape_nv.copy(), shape_area=s.area.copy(),
                    density=s.scene.particles.density.copy(),
                    initial_position=self.initial_position.copy(),
                    initial_angle=self.initial_angle.copy())

    def frame(self):
        s = self.sim
        out = dict(step=s.step, time=s.time, position=s.pos.copy(), angle=s.ang.copy(),
                   velocity=s.vel.copy(), spin=s.spin.copy())
        out.update(s.contacts())
        b = s.effect(MembranePressure).outline(s)
        out["boundary"] = b
        area = self._area()
        height = s.wall_point[1, 1] - s.wall_point[0, 1]
        width = area / height
        out["axial_strain"] = (self.height0 - height) / self.height0
        out["volumetric_strain"] = (self.area0 - area) / self.area0
        out["specimen_area"] = area
        out["sigma1_boundary"] = float(s.wall_force("top")[1]) / width
        out["sigma3_boundary"] = self.sigma3
        d = float(np.mean(s.size))
        rho = float(np.mean(s.scene.particles.density))
        out["inertial_number"] = self.strain_rate * d * np.sqrt(rho / self.sigma3)
        out["energy"] = s.energy()
        return out

    def save_checkpoint(self, path):
        path = os.fspath(path)
        self.sim.save_checkpoint(path)
        meta = dict(sigma3=self.sigma3, strain_rate=self.strain_rate, height0=self.height0,
                    area0=self.area0, initial_position=self.initial_position.tolist(),
                    initial_angle=self.initial_angle.tolist())
        with open(path + ".json.tmp", "w") as fh:
            json.dump(meta, fh)
        os.replace(path + ".json.tmp", path + ".json")

    @classmethod
    def from_checkpoint(cls, path):
        path = os.fspath(path)
        sim = Simulation.from_checkpoint(path)
        with open(path + ".json") as fh:
            meta = json.load(fh)
        return cls(sim, meta["sigma3"], meta["strain_rate"], meta["height0"], meta["area0"],
                   meta["initial_position"], meta["initial_angle"])


class StandinFactory:
    """The experiment's factory protocol (shapes, specimen, build, from_checkpoint) for the stand-in."""

    def shapes(self, cfg):
        return standin_shapes(cfg.specimen.mean_size, cfg.specimen.seed)

    def specimen(self, cfg, progress=None):
        return None

    def build(self, cfg, specimen, dt):
        m, ld = cfg.material, cfg.loading
        if dt is None:
            import biaxial

            dt = ld.safety_factor * biaxial.critical_time_step(self.shapes(cfg), m, ld)
        return StandinBiaxialTest.build(cfg.specimen.n_particles, ld.sigma3, ld.axial_strain_rate,
                                        size=cfg.specimen.mean_size,
                                        normal_stiffness=m.normal_stiffness, friction=m.friction,
                                        seed=cfg.specimen.seed, density=m.density, dt=dt,
                                        density_scaling=ld.density_scaling)

    def from_checkpoint(self, path, cfg=None, specimen_path=None):
        return StandinBiaxialTest.from_checkpoint(path)
