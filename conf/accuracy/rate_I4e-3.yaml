# @package _global_
# inertial number 4e-3 by the strain rate
loading:
  axial_strain_rate: 2.5
