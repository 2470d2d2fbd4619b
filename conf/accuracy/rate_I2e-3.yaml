# @package _global_
# inertial number 2e-3 by the strain rate
defaults:
  - _base
loading:
  axial_strain_rate: 1.25
