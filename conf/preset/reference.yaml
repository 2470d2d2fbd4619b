# @package _global_
# The accuracy study's converged reference (docs/accuracy_cost.md): k_n/sigma3 = 1e5,
# I = 4e-4, safety 0.25, 14 x the fast preset's steps. Needs a specimen consolidated at
# k_n = 1e10 Pa (for the shipped one: data/specimen_1500_delta0_kn1e10.nc, made by
# `python experiments/accuracy_cost.py specimens --only reference_kn1e5`). Until
# 2026-12-21 this preset was the study's member `reference` (k_n/sigma3 = 3e4), which the
# 1e5 run found 0.011 low on the steady global void ratio (the noise bound is 0.010).
material:
  normal_stiffness: 1.0e10
  restitution: 0.2
loading:
  axial_strain_rate: 0.25
  density_scaling: 100.0
  safety_factor: 0.25
  local_damping: 0.0
specimen:
  path: data/specimen_1500_delta0_kn1e10.nc
