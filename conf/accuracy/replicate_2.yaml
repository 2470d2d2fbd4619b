# @package _global_
# replicate 2 of preset_fast: random initial velocities of 1e-3 x the platen speed (seed 2), run-to-run noise
defaults:
  - /preset/fast
loading:
  perturbation: 1.0e-3
  perturbation_seed: 2
