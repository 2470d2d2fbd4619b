# @package _global_
# independent specimen (fabricate(1500, seed=3)), default settings: noise floor
defaults:
  - _base
specimen:
  path: data/specimen_1500_seed3.nc
