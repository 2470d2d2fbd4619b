# @package _global_
# inertial number 2e-3 by the strain rate
loading:
  axial_strain_rate: 1.25
