# @package _global_
# inertial number 4e-3 by the strain rate
defaults:
  - _base
loading:
  axial_strain_rate: 2.5
