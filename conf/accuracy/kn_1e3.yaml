# @package _global_
# k_n / sigma3 = 1e3
defaults:
  - _base
material:
  normal_stiffness: 1.0e8
specimen:
  path: data/specimen_1500_delta0_kn1e8.nc   # the shipped specimen consolidated again at this stiffness
