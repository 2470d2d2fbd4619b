"""The library's defaults for a biaxial test, in one place: the main job's settings.

``dembench.loading.BiaxialTest`` takes its defaults from :data:`MATERIAL` and
:data:`LOADING`, and so do the experiments' structured configuration
(experiments/_config.py, ``MaterialConfig`` and ``LoadingConfig``; its null strain rate is
:meth:`Loading.strain_rate_at` too) and through it the main job, so
``BiaxialTest(specimen)`` in a notebook runs the test that ``python experiments/biaxial.py``
runs on the same specimen. The paper's experiments make their specimens with
:data:`SIZE_EFFECT` and :data:`BEDDING_SWEEP` (``dembench.experiment.Protocol.paper``).

They are the accuracy study's ``fast`` preset (docs/accuracy_cost.md, member
``preset_fast``; conf/preset/fast.yaml pins its numbers, the strain rate 1.25 1/s at any
sigma3 included, for the study and for ``+preset=fast``): k_n / sigma3 =
3e4, inertial number I = 2e-3 (strain rate 1.25/s with density scaling 100, on
1 mm pentagons of 2650 kg/m^3 at 100 kPa), time step 0.7 x the critical one,
restitution 0.2. Against the study's converged reference (k_n / sigma3 = 1e5,
I = 4e-4, safety 0.25) it is inside the seed-to-seed and run-to-run noise on
all nine quantities it measures (the peak stress ratio and its strain; the
steady stress ratio, global void ratio and dilation; the band void ratio,
inclination and width; the energy balance), the fastest setting that is, at
3.3 x less CPU time than the settings before it (k_n / sigma3 = 1e4, I = 8e-4,
safety 0.35) and 10 x less than the reference.

The stiffness is not a default of ``BiaxialTest``: a specimen's contacts are in
equilibrium only at the stiffness it was consolidated with, so the test takes
the specimen's (``Specimen.attrs["normal_stiffness"]``); the shipped
data/specimen_1500_delta0_kn3e9.nc is consolidated at :data:`MATERIAL`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .checks import check_range


@dataclass(frozen=True)
class Material:
    """Particle and contact properties.

    Attributes
    ----------
    density : kg/m^3 (quartz)
    normal_stiffness : k_n of the contact law, Pa; k_n / sigma3 = 3e4 at 100 kPa
    friction : particle-particle friction coefficient: tan 30 deg to three digits, the
        polygon DEM calibration the seed paper uses (the main job's runs have 0.577)
    platen_friction : particle-platen friction coefficient: tan 10 deg to three digits
    stiffness_ratio : k_t / k_n
    restitution : coefficient of restitution that sets the viscous contact damping (zeta
        = 0.46): the elastic waves of the platen start and of rearrangements are damped
        within a few contact periods, which e = 0.5 (zeta = 0.22) does not; the price,
        a critical step 0.64 x the undamped one, is counted in the time step
    """

    density: float = 2650.0
    normal_stiffness: float = 3e9
    friction: float = 0.577
    platen_friction: float = 0.176
    stiffness_ratio: float = 0.5
    restitution: float = 0.2


@dataclass(frozen=True)
class Loading:
    """How the biaxial test loads the specimen.

    Attributes
    ----------
    sigma3 : confining (membrane) stress, Pa
    axial_strain_rate : nominal axial strain rate of the platens, 1/s
    density_scaling : factor on the particles' inertia; with it the inertial number is
        I = rate d sqrt(scaling rho / sigma3) = 2e-3 for the shipped specimen
    safety_factor : time step / critical time step, the critical step counting the
        contact network and the dashpots (``Simulation.critical_time_step``); 0.7 is the
        longest step the study recommends (its stability case balances energy to 7.2e-3
        of the walls' work at k_n / sigma0 = 3e4, against the bound 1e-2)
    local_damping : Cundall local damping coefficient (0: none; the dashpots damp)
    lateral : "membrane" (flexible, pressure on the outline) or "walls" (rigid servo
        walls, a baseline)
    ramp_strain : axial strain over which the platen speed rises from zero
    perturbation : rms of random initial velocities / platen speed (0: none; a replicate
        of a run has a small one)
    final_axial_strain : where the main job stops (the library's test runs as long as
        it is told)
    """

    sigma3: float = 100e3
    axial_strain_rate: float = 1.25
    density_scaling: float = 100.0
    safety_factor: float = 0.7
    local_damping: float = 0.0
    lateral: str = "membrane"
    ramp_strain: float = 2e-3
    perturbation: float = 0.0
    final_axial_strain: float = 0.15

    def strain_rate_at(self, sigma3: float, density_scaling: float) -> float:
        """The axial strain rate, 1/s, that keeps this loading's inertial number at ``sigma3``
        (Pa) and ``density_scaling``, for particles of the same size and density.

        I = rate d sqrt(scaling rho / sigma3), so the rate goes as sqrt(sigma3 / scaling):
        1.25 1/s at the presets' 100 kPa and scaling 100 (exactly), 0.395 at 10 kPa. The
        accuracy study measured its errors at the presets' I, not at the rate. ValueError
        naming the parameter for sigma3 <= 0 or density_scaling < 1.
        """
        sigma3 = check_range("sigma3", sigma3, 0.0, low_open=True)
        density_scaling = check_range("density_scaling", density_scaling, 1.0)
        return self.axial_strain_rate * math.sqrt(sigma3 / self.sigma3 * self.density_scaling
                                                  / density_scaling)


@dataclass(frozen=True)
class Fabrication:
    """How the shipped specimen was made (``dembench.specimen.fabricate(1500, seed=0)``).

    Attributes
    ----------
    n_particles : pentagons in the specimen
    height_to_width : H / W of the trimmed specimen (the seed paper's)
    delta : bedding angle, degrees
    spread : standard deviation of the long-axis angles at deposition, degrees
    mean_size : mean equivalent diameter, m
    size_range : (low, high) sizes, x mean_size
    aspect_ratio : elongation of the pentagons
    consolidation_friction : interparticle friction while consolidating to sigma0; low, so
        that the specimen reaches the dense state (e = 0.158 at k_n = 1e9 Pa)
    seed : of the deposit (numpy's default_rng)
    """

    n_particles: int = 1500
    height_to_width: float = 2.2
    delta: float = 0.0
    spread: float = 10.0
    mean_size: float = 1e-3
    size_range: tuple = (0.6, 1.4)
    aspect_ratio: float = 1.4
    consolidation_friction: float = 0.03
    seed: int = 0


@dataclass(frozen=True)
class PaperFabrication:
    """How one of the seed paper's experiments makes its specimens from its deposits.

    ``dembench.experiment.Protocol.paper`` builds an experiment on these, and the
    experiments' configs (conf/experiment/<kind>.yaml) take them as their defaults, so a
    notebook and ``python experiments/paper.py`` make the same specimens (the same
    ``Protocol.digest``). docs/experiments.md ("Keeping the bedding", and the size effect's
    specimens and e0) has the measurements behind each value.

    Attributes
    ----------
    seed : replicate r's deposit is pluviated with seed + r
    deposition_friction : interparticle friction while the deposit rains: it sets the
        density a restrained consolidation keeps
    release_friction : restrained consolidation: the release's friction, the e0 search's
        first trial
    void_ratio_definition : the definition e0 is judged on ("outline": global.nc's
        ``void_ratio``; "interior": its ``void_ratio_interior``, without the surface voids,
        whose share grows as a specimen shrinks)
    bedding_tolerance : deg, or None: a sweep's specimen further than this off delta is cut
        again (the size effect's B and C are cut from A and cannot be)
    align_bedding : turn the cut so that its long axes point at delta
    consolidation_rotation : "restrained" (torsional springs while compacting, then the
        release) or "free"
    consolidation_friction : the compaction's friction (the spring stage's when restrained)
    target_void_ratio : e0 every specimen is consolidated to (the seed paper's 0.173)
    void_ratio_tolerance : accepted |e0 - target_void_ratio|
    void_ratio_slope : d e0 / d friction that places the search's second trial
    bedding_attempts : cuts at most per specimen with ``bedding_tolerance``
    """

    seed: int
    deposition_friction: float
    release_friction: float
    void_ratio_definition: str
    bedding_tolerance: float | None
    align_bedding: bool = True
    consolidation_rotation: str = "restrained"
    consolidation_friction: float = 0.0
    target_void_ratio: float | None = 0.173
    void_ratio_tolerance: float = 0.005
    void_ratio_slope: float | None = 0.09
    bedding_attempts: int = 3


SIZE_EFFECT = PaperFabrication(seed=0, deposition_friction=0.3, release_friction=0.3,
                               void_ratio_definition="interior", bedding_tolerance=None)
"""Example I: deposits at friction 0.3, released from 0.3 on; e0 on the interior, since B and
C are smaller than A and the outline's surface voids would weigh more in them (the reduced run
of 2026-12-24: e0, bedding and anisotropy kept in 9, 9 and 8 of 9 specimens)."""

BEDDING_SWEEP = PaperFabrication(seed=100, deposition_friction=0.3, release_friction=0.3,
                                 void_ratio_definition="interior", bedding_tolerance=2.0)
"""Example II: the size effect's deposits and release; a specimen more than 2 deg off delta is
cut again (the reduced run of 2026-12-24: bedding, anisotropy kept and e0 in 21, 17 and 21 of
21 specimens with 22 cuts, in 38 min; from deposits at friction 0 released from 0.2 on, e0 on
the outline: 20, 15 and 21 with 30 cuts, in 55 min)."""

PAPER_FABRICATION = {"size_effect": SIZE_EFFECT, "bedding_sweep": BEDDING_SWEEP}
"""Each experiment's :class:`PaperFabrication`, by ``Protocol.kind``."""

DEPOSIT_NORMAL_STIFFNESS = 1e9
"""k_n while a deposit rains, Pa: the shipped specimen's (only the deposit's fabric is kept; the
specimens are consolidated at the test's stiffness)."""

FABRICATION = Fabrication()
"""The shipped specimen's fabrication: ``dembench.specimen``'s defaults and the experiments'
``FABRICATION_DEFAULTS`` (a specimen made with ``specimen.path=null``)."""

MATERIAL = Material()
"""The default material (the ``fast`` preset's)."""

LOADING = Loading()
"""The default loading (the ``fast`` preset's)."""

BIAXIAL_BEFORE_PRESETS = dict(inertial_number=1e-3, density_scaling=1.0, safety_factor=0.35,
                              friction=float(np.tan(np.radians(30))),
                              platen_friction=float(np.tan(np.radians(10))))
"""``BiaxialTest``'s defaults until 2026-12-24 (I = 1e-3 without density scaling, 0.35 x the
critical step, friction tan 30 deg and platen friction tan 10 deg to full precision): what the
stored reference trajectories, BENCHMARKS.md's biaxial rates and the boundary study were
recorded with, so that those can be made again."""
