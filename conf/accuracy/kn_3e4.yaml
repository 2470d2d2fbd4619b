# @package _global_
# k_n / sigma3 = 3e4
defaults:
  - _base
material:
  normal_stiffness: 3.0e9
specimen:
  path: data/specimen_1500_delta0_kn3e9.nc   # the shipped specimen consolidated again at this stiffness
