# @package _global_
# the main job's settings (k_n/sigma3 = 1e4, I = 8e-4, safety 0.35, e = 0.2), for reference
defaults:
  - _base

