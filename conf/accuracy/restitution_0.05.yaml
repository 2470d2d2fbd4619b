# @package _global_
# contact damping: restitution 0.05
material:
  restitution: 0.05
