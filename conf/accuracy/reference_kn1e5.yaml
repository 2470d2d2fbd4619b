# @package _global_
# the reference at k_n / sigma3 = 1e5 (I = 4e-4, safety 0.25): the reference's stiffness convergence
defaults:
  - /preset/reference
material:
  normal_stiffness: 1.0e10
specimen:
  path: data/specimen_1500_delta0_kn1e10.nc   # the shipped specimen consolidated again at this stiffness
