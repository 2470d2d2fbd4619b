# @package _global_
# output interval: 300 frames over the test
output:
  n_frames: 300
