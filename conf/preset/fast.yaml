# @package _global_
# The main job's defaults, pinned: the cheapest setting the accuracy study measured inside the
# seed-to-seed noise of its reference on 8 of 9 quantities (docs/accuracy_cost.md, member
# `preset_fast`; outside on the band width, whose floor is too tight): k_n/sigma3 = 3e4,
# I = 2e-3 (strain rate 1.25/s with density scaling 100, pinned: I = 2e-3 at 100 kPa only;
# the main job's and the paper's configs leave the rate null, which keeps I at any sigma3),
# dt = 0.7 x critical, restitution 0.2.
# Needs a specimen consolidated at k_n = 3e9 Pa (the shipped one: data/specimen_1500_delta0_kn3e9.nc).
material:
  normal_stiffness: 3.0e9
  restitution: 0.2
loading:
  axial_strain_rate: 1.25
  density_scaling: 100.0
  safety_factor: 0.7
  local_damping: 0.0
specimen:
  path: data/specimen_1500_delta0_kn3e9.nc
