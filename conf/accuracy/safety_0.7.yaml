# @package _global_
# time step 0.7 x critical
loading:
  safety_factor: 0.7
