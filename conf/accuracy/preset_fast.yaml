# @package _global_
# the fast preset: k_n/sigma3 = 3e4, I = 2e-3, safety 0.7 (e = 0.2)
defaults:
  - /preset/fast
