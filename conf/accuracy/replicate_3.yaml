# @package _global_
# replicate 3 of preset_fast: random initial velocities of 1e-3 x the platen speed (seed 3), run-to-run noise
defaults:
  - /preset/fast
loading:
  perturbation: 1.0e-3
  perturbation_seed: 3
