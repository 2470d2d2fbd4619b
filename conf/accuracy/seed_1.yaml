# @package _global_
# independent specimen (fabricate(1500, seed=1)), default settings: noise floor
defaults:
  - _base
specimen:
  path: data/specimen_1500_seed1.nc
