# @package _global_
# the study's first reference: k_n/sigma3 = 3e4, I = 4e-4, safety 0.25 (4.8 x the default's steps)
material:
  normal_stiffness: 3.0e9
  restitution: 0.2
loading:
  axial_strain_rate: 0.25
  density_scaling: 100.0
  safety_factor: 0.25
  local_damping: 0.0
specimen:
  path: data/specimen_1500_delta0_kn3e9.nc
