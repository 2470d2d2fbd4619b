# @package _global_
# time step 0.2 x critical
loading:
  safety_factor: 0.2
