# @package _global_
# contact damping: restitution 0.05
defaults:
  - _base
material:
  restitution: 0.05
