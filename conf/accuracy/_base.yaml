# @package _global_
# The study's base: the main job's defaults when the study ran (k_n/sigma3 = 1e4, I = 8e-4 by
# strain rate 0.5/s and density scaling 100, dt = 0.35 x critical, restitution 0.2, no local
# damping, the shipped specimen). Every setting composes on it, so the study's members stay
# what they were when the main job's defaults change. Not a setting itself (leading _).
material:
  normal_stiffness: 1.0e9
  restitution: 0.2
loading:
  axial_strain_rate: 0.5
  density_scaling: 100.0
  safety_factor: 0.35
  local_damping: 0.0
specimen:
  path: data/specimen_1500_delta0.nc
