# @package _global_
# inertial number 4e-4 by the strain rate
defaults:
  - _base
loading:
  axial_strain_rate: 0.25
