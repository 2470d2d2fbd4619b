# @package _global_
# the converged reference: k_n/sigma3 = 3e4, I = 2e-4, safety 0.25
material:
  normal_stiffness: 3.0e9
loading:
  axial_strain_rate: 0.125
  safety_factor: 0.25
