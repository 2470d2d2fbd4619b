# @package _global_
# output interval: 50 frames over the test
output:
  n_frames: 50
