# @package _global_
# The main job's settings, pinned (docs/accuracy_cost.md: measured as the study's `default`
# member): k_n/sigma3 = 1e4, I = 8e-4 (strain rate 0.5/s with density scaling 100),
# dt = 0.35 x critical, restitution 0.2, no local damping.
material:
  normal_stiffness: 1.0e9
  restitution: 0.2
loading:
  axial_strain_rate: 0.5
  density_scaling: 100.0
  safety_factor: 0.35
  local_damping: 0.0
