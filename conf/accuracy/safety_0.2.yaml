# @package _global_
# time step 0.2 x critical
defaults:
  - _base
loading:
  safety_factor: 0.2
