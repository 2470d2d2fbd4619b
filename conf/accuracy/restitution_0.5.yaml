# @package _global_
# contact damping: restitution 0.5
material:
  restitution: 0.5
