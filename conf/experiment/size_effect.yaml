# Example I of the seed paper: specimen A pluviated with horizontal bedding, B and C trimmed
# out of A's centre (H/W 2.2), each consolidated at sigma0 = loading.sigma3 (100 kPa) to
# e0 = 0.173, then compressed at the same strain rate at sigma3 = 100 kPa.
# Replicates are independent deposits (replicate r: seed + r). Scales (scale=...):
#   full     18000 / 9000 / 4500 to 24 % (the paper)
#   medium   2000 / 1000 / 500, 3 replicates, to 24 % (a band fits: W ~ 30 diameters at 2000)
#   reduced  800 / 400 / 200, 3 replicates, to 24 % (predicted ~1 h on 2 free cores: the
#            issue's time target; the smallest are only ~10 diameters wide)
#   smoke    200 / 100 / 50, 2 replicates, to 2 %, shortened fabrication (the test suite)
# The settings of how the specimens are made are the library's (dembench/presets.py,
# SIZE_EFFECT; dembench.experiment.Protocol.paper builds the same protocol in a notebook), which
# the schema node experiment_schema/size_effect (experiments/_config.py) carries, so they are
# stated once; `python experiments/paper.py experiment=size_effect --cfg job` prints them;
# override any with experiment.<key>=<value> (delta 0, the bedding angle, is the schema's):
#   target_void_ratio 0.173 (the paper's e0; null: one consolidation at consolidation_friction,
#   whatever e0 it gives), void_ratio_tolerance 0.005; a specimen the search cannot bring within
#   the tolerance is used, with a warning (void_ratio_reached = 0).
#   void_ratio_definition interior: e0 is judged on global.nc's void_ratio_interior, the specimen
#   less a layer one mean diameter deep along the membrane. The outline's void_ratio also counts
#   the surface voids the membrane spans, a share that grows as the specimen shrinks
#   (0.012-0.035 at 200 pentagons, 0.005-0.021 at 800 in the runs kept in data/experiments): B
#   and C cut from A, consolidated alike, have one interior e0, and consolidated to one outline
#   e0 they would differ in their bulk.
#   deposition_friction 0.3; align_bedding true; consolidation_rotation restrained;
#   consolidation_friction 0 (the spring stage's); release_friction 0.3 (the e0 search's first
#   trial); void_ratio_slope 0.09 (d e0 / d release friction: the search's second trial, the
#   sweep's); seed 0.
# How the specimens are made (docs/experiments.md, "Keeping the bedding"): the deposit rains
# at deposition_friction; align_bedding turns it by delta plus the smallest correction (within
# 10 deg) that points A's long axes at delta, and B and C are cut out of A's centre turned
# within A (by what keeps them inside it) so that theirs do too; consolidation_rotation
# restrained compacts with a torsional spring on every particle at consolidation_friction,
# then releases the springs at release_friction; e0 is searched on the release friction, from
# release_friction on (the spring stage runs once for all trials). The deposit's friction sets
# the density the springs keep: restrained 800s from deposits at friction 0 came to interior
# e0 0.13-0.14 whatever the frictions; from deposits at 0.5 they reached 0.173 only with
# releases at 0.06-0.13, which turned the particles (anisotropy -3 to -21 %); from deposits at
# 0.3 with releases at 0.12-0.3 (1-4 trials), -2 to -15 % (2026-12-24, docs/experiments.md).
# The former protocol (align_bedding false, rotation free, consolidation_friction 0.03, outline
# e0: the runs kept before 2026-12-24) reached its e0 but turned the 200-pentagon specimens'
# long axes by up to 11 deg and cut every specimen's anisotropy by 18-38 %.
defaults:
  - /experiment_schema/size_effect@_here_
  - _self_
scales:
  full:
    factors: [18000, 9000, 4500]
    replicates: 1
    final_axial_strain: 0.24
    n_frames: 240
  medium:
    factors: [2000, 1000, 500]
    replicates: 3
    final_axial_strain: 0.24
    n_frames: 120
  reduced:
    factors: [800, 400, 200]
    replicates: 3
    final_axial_strain: 0.24
    n_frames: 120
  smoke:
    factors: [200, 100, 50]
    void_ratio_search: false   # one consolidation: the test suite's budget
    replicates: 2
    final_axial_strain: 0.02
    n_frames: 8
    # settled in fewer steps by a stronger deposition gravity; consolidation cut short
    pluviation: {gravity: 5000.0, max_steps: 60000}
    consolidation: {max_steps: 30000, tolerance: 0.05, kinetic_tolerance: 1.0e-3}
