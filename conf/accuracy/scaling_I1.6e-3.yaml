# @package _global_
# inertial number 1.6e-3 by density scaling 400
loading:
  density_scaling: 400.0
