# @package _global_
# k_n / sigma3 = 1e5
material:
  normal_stiffness: 1.0e10
