# @package _global_
# the converged reference: k_n/sigma3 = 3e4, I = 4e-4, safety 0.25 (4.8 x the default's steps)
defaults:
  - /preset/reference
