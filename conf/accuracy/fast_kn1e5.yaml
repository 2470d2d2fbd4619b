# @package _global_
# the fast preset at k_n / sigma3 = 1e5: the stiffness convergence of the fast end
defaults:
  - /preset/fast
material:
  normal_stiffness: 1.0e10
specimen:
  path: data/specimen_1500_delta0_kn1e10.nc   # the shipped specimen consolidated again at this stiffness
