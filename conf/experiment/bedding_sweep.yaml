# Example II of the seed paper: one deposit per replicate, turned by the bedding angle delta,
# trimmed to H/W 2.2 and consolidated at sigma0 = loading.sigma3 (100 kPa) to e0 = 0.173,
# then compressed at sigma3 = 100 kPa; otherwise identical. Replicates are independent
# deposits (replicate r: seed + r). Scales (scale=...):
#   full     4500 pentagons per specimen (the paper's smallest), 7 angles, to 24 %
#   medium   1000 pentagons, 7 angles, 3 replicates, to 24 %
#   reduced  200 pentagons, 7 angles, 3 replicates, to 24 % (predicted ~1 h on 2 free cores:
#            the issue's time target; ~10 diameters wide)
#   smoke    100 pentagons, 0 / 45 / 90 deg, 2 replicates, to 2 % (the test suite)
# The settings of how the specimens are made are the library's (dembench/presets.py,
# BEDDING_SWEEP; dembench.experiment.Protocol.paper builds the same protocol in a notebook),
# which the schema node experiment_schema/bedding_sweep (experiments/_config.py) carries, so they
# are stated once; `python experiments/paper.py experiment=bedding_sweep --cfg job` prints them;
# override any with experiment.<key>=<value>:
#   deposition_friction 0.3 (as the size effect's); align_bedding true; bedding_tolerance 2 and
#   bedding_attempts 3; consolidation_rotation restrained; consolidation_friction 0 (the spring
#   stage's); release_friction 0.3 (the e0 search's first trial); void_ratio_slope 0.09;
#   target_void_ratio 0.173 on void_ratio_definition interior (global.nc's void_ratio_interior,
#   without the surface voids), void_ratio_tolerance 0.005; seed 100.
# How the specimens are made (docs/experiments.md, "Keeping the bedding"): the deposit rains at
# deposition_friction; align_bedding turns it by delta plus the smallest correction (within 10
# deg) that points the trimmed specimen's long axes at delta (dembench.specimen.trim_at_bedding:
# a cut of a few hundred pentagons is otherwise off by up to 9 deg); consolidation_rotation
# restrained compacts with a torsional spring on every particle at consolidation_friction, then
# releases the springs at release_friction.
# Every specimen is consolidated to the paper's e0 = 0.173 (within void_ratio_tolerance) by
# searching the friction that sets it: the release's for a restrained consolidation (from
# release_friction on), else the compaction's (from consolidation_friction on). null: one
# consolidation, whatever e0 it gives. A specimen that misses the target is used as it is, with
# a warning (void_ratio_reached = 0).
# A consolidated specimen more than bedding_tolerance (deg) off delta is replaced by another cut
# of the deposit (moved across its width by a quarter of it, alternately to either side), up to
# bedding_attempts cuts; the first within the tolerance is kept, else the nearest. null: the
# first cut, whatever its bedding (the runs kept before 2026-12-23).
# The search's second trial goes where void_ratio_slope (d e0 / d release friction) puts the
# target (the reduced sweep of 2026-12-23: 0.067-0.124, median 0.090, from the first trial to
# the kept one), rather than to friction 0, whose release took ~5 x the steps of another.
# The former protocol (deposition_friction 0.5, align_bedding false, rotation free,
# consolidation_friction 0.03, and bedding_tolerance null) reached e0 but left 19 of the reduced
# sweep's 21 specimens more than 2 deg off delta. Until 2026-12-24 the deposits rained at friction
# 0 and were released from 0.2 on with e0 on the outline (experiment.deposition_friction=0
# experiment.release_friction=0.2 experiment.void_ratio_definition=outline): 13 of 21 first cuts
# within 2 deg (30 cuts in all), 15 of 21 kept their anisotropy, 55 min for the reduced scale;
# at friction 0.3, 20 of 21 first cuts (22 cuts in all), 17 kept it, in 38 min.
defaults:
  - /experiment_schema/bedding_sweep@_here_
  - _self_
scales:
  full:
    factors: [0, 15, 30, 45, 60, 75, 90]
    n_particles: 4500
    replicates: 1
    final_axial_strain: 0.24
    n_frames: 240
  medium:
    factors: [0, 15, 30, 45, 60, 75, 90]
    n_particles: 1000
    replicates: 3
    final_axial_strain: 0.24
    n_frames: 120
  reduced:
    factors: [0, 15, 30, 45, 60, 75, 90]
    n_particles: 200
    replicates: 3
    final_axial_strain: 0.24
    n_frames: 120
  smoke:
    factors: [0, 45, 90]
    void_ratio_search: false   # one consolidation: the test suite's budget
    bedding_attempts: 1        # and one cut
    n_particles: 100
    replicates: 2
    final_axial_strain: 0.02
    n_frames: 8
    # settled in fewer steps by a stronger deposition gravity; consolidation cut short
    pluviation: {gravity: 5000.0, max_steps: 60000}
    consolidation: {max_steps: 30000, tolerance: 0.05, kinetic_tolerance: 1.0e-3}
