# Biaxial compression at constant sigma3 (experiments/biaxial.py).
# Every key is checked against the dataclasses in experiments/_config.py: a typo or a
# wrong type fails at composition, naming the key. Physical ranges are checked next,
# before anything is simulated.
defaults:
  - biaxial_schema
  - specimen: shipped
  - material: pentagon_sand
  - loading: constant_sigma3
  - output: default
  - _self_

name: biaxial
resume: null        # resume=<run dir> continues a killed run from its checkpoint

hydra:
  run:
    dir: ${dembench_run_dir:${resume},outputs/biaxial/${now:%Y-%m-%d_%H-%M-%S}}
  sweep:
    dir: multirun/biaxial/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
