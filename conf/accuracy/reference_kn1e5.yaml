# @package _global_
# the reference at k_n / sigma3 = 1e5 (I = 4e-4, safety 0.25): the reference preset since 2026-12-21
defaults:
  - /preset/reference
