# @package _global_
# k_n / sigma3 = 3e3
defaults:
  - _base
material:
  normal_stiffness: 3.0e8
specimen:
  path: data/specimen_1500_delta0_kn3e8.nc   # the shipped specimen consolidated again at this stiffness
