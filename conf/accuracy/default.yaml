# @package _global_
# the study's base: the main job's settings before 2026-12-16 (k_n/sigma3 = 1e4, I = 8e-4, safety 0.35, e = 0.2)
defaults:
  - _base

