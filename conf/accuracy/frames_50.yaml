# @package _global_
# output interval: 50 frames over the test
defaults:
  - _base
output:
  n_frames: 50
