# @package _global_
# inertial number 1.6e-3 by density scaling 400
defaults:
  - _base
loading:
  density_scaling: 400.0
