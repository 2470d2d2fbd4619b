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
# consolidation_friction, whatever e0 it gives. A specimen still looser than the target at
# friction 0 is used as it is, with a warning (void_ratio_reached = 0).
target_void_ratio: 0.173
# How the specimens are made (docs/experiments.md, "Keeping the bedding"): the deposit rains at
# deposition_friction; consolidation_rotation free lets the particles turn while compacting
# (it reaches e0, but at 200 pentagons moved the long axes by up to 13 deg and cut the
# anisotropy by 18-43 %); restrained holds them by springs and releases at friction 0.5 (with
# deposition_friction 0 and consolidation_friction 0 it kept the bedding within 1.1 deg and
# 4 %, but left e0 at 0.19-0.20 in the reduced sweep and made its specimens ~2 x dearer).
deposition_friction: 0.5
consolidation_rotation: free
consolidation_friction: 0.03   # the search's first trial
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
