# @package _global_
# Cundall local damping 0.1 beside the contact damping
defaults:
  - _base
loading:
  local_damping: 0.1
