# @package _global_
# independent specimen (fabricate(1500, seed=2)), default settings: noise floor
defaults:
  - _base
specimen:
  path: data/specimen_1500_seed2.nc
