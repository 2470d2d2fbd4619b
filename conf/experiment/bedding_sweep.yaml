# Example II of the seed paper: one deposit per replicate, turned by the bedding angle delta,
# trimmed to H/W 2.2 and consolidated at sigma0 = loading.sigma3 (100 kPa) to e0 = 0.173,
# then compressed at sigma3 = 100 kPa; otherwise identical. Replicates are independent
# deposits (replicate r: seed + r). Scales (scale=...):
#   full     4500 pentagons per specimen (the paper's smallest), 7 angles, to 24 %
#   medium   1000 pentagons, 7 angles, 3 replicates, to 24 %
#   reduced  200 pentagons, 7 angles, 3 replicates, to 24 % (predicted ~1 h on 2 free cores:
#            the issue's time target; ~10 diameters wide)
#   smoke    100 pentagons, 0 / 45 / 90 deg, 2 replicates, to 2 % (the test suite)
kind: bedding_sweep
# Every specimen is consolidated to the paper's e0 = 0.173 (within void_ratio_tolerance, on
# global.nc's definition) by searching the consolidation friction: 1-3 consolidations per
# specimen measured instead of one (docs/experiments.md). null: one consolidation at
# consolidation_friction, whatever e0 it gives (0.159-0.172 at the medium scale).
target_void_ratio: 0.173
# The bedding through consolidation: the deposit rains at friction 0 (dense, bedding kept),
# then each specimen is compacted with its particles held at their deposit angles by
# torsional springs and released at friction 0.5 (rotation restrained): at 200 pentagons the
# long axes moved by <= 1.1 deg and the anisotropy by <= 4 %, e0 0.174-0.186; the former
# protocol (deposit at 0.5, free) moved them by up to 13 deg and 18-43 % (docs/experiments.md).
deposition_friction: 0.0
consolidation_rotation: restrained
consolidation_friction: 0.0   # the search's first trial: the densest a restrained stage gets
seed: 100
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
    n_particles: 100
    replicates: 2
    final_axial_strain: 0.02
    n_frames: 8
    # settled in fewer steps by a stronger deposition gravity; consolidation cut short
    pluviation: {gravity: 5000.0, max_steps: 60000}
    consolidation: {max_steps: 30000, tolerance: 0.05, kinetic_tolerance: 1.0e-3}
