# @package _global_
# time step 0.5 x critical
loading:
  safety_factor: 0.5
