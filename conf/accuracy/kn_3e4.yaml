# @package _global_
# k_n / sigma3 = 3e4
material:
  normal_stiffness: 3.0e9
