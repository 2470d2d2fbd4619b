# Biaxial compression at constant sigma3 (experiments/biaxial.py).
# Every key is checked against the dataclasses in experiments/_config.py: a typo or a
# wrong type fails at composition, naming the key. Physical ranges are checked next,
# before anything is simulated (the table of ranges: experiments/_config.py, docs/runs.md).
defaults:
  - biaxial_schema
  - specimen: shipped
  - material: pentagon_sand
  - loading: constant_sigma3
  - output: default
  - override hydra/job_logging: console
  - _self_

name: biaxial
resume: null        # resume=<run dir> continues a killed run from its checkpoint
overwrite: false    # true: replace the started or finished run in the run folder
max_predicted_days: 7.0   # refuse a run predicted to take longer; null: no bound

hydra:
  # Hydra writes nothing into the run folder itself: the run writes .hydra/ once it holds
  # the folder's lock, for a new run only (a resumed run keeps the original record).
  output_subdir: null
  run:
    # the launching process's pid keeps runs started in the same second apart
    dir: ${dembench_run_dir:${resume},outputs/biaxial/${now:%Y-%m-%d_%H-%M-%S}_${dembench_pid:}}
  sweep:
    dir: multirun/biaxial/${now:%Y-%m-%d_%H-%M-%S}_${dembench_pid:}
    subdir: ${hydra.job.num}
  callbacks:
    # every member of a command-line sweep is checked before the first one runs
    validate_sweep:
      _target_: _config.ValidateSweep
