# @package _global_
# inertial number 1e-2 by the strain rate
defaults:
  - _base
loading:
  axial_strain_rate: 6.25
