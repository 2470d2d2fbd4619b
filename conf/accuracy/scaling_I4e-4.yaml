# @package _global_
# inertial number 4e-4 by density scaling 25 (same cost as rate_I4e-4)
loading:
  density_scaling: 25.0
