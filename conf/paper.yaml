# The seed paper's experiments (experiments/paper.py): Example I (experiment=size_effect) and
# Example II (experiment=bedding_sweep), each at a scale (scale=full | reduced | smoke).
# Every member is a biaxial test with the main job's settings (the fast preset,
# conf/preset/fast.yaml) on a specimen the experiment makes (dembench.experiment).
defaults:
  - paper_schema
  - specimen: shipped          # replaced per member by the experiment's specimen file
  - material: pentagon_sand
  - loading: constant_sigma3
  - output: default
  - preset: fast
  - experiment: ???
  - override hydra/job_logging: console
  - _self_

scale: reduced
dir: null           # the experiment's folder; null: outputs/experiments/<kind>_<scale>
dry_run: false      # true: print the plan and the predicted time, run nothing
launch:
  launcher: joblib  # joblib (local, launch.jobs at a time) | submitit_local | slurm
  jobs: 2
  threads_per_job: 1
member:
  index: null       # set by the experiment's own multirun (one member per job)
name: paper
# The fast preset pins the strain rate at 1.25 1/s, its inertial number 2e-3 at its 100 kPa; the
# experiments keep that inertial number at whatever loading.sigma3 they run at (null: the
# presets' I, dembench.presets.LOADING.strain_rate_at; 1.25 1/s at 100 kPa, as before)
loading:
  axial_strain_rate: null

hydra:
  output_subdir: null
  run:
    dir: ${dembench_experiment_dir:${dir},${experiment.kind},${scale}}
  sweep:
    dir: ${dembench_experiment_dir:${dir},${experiment.kind},${scale}}
    subdir: ${dembench_member_name:${experiment.kind},${scale},${member.index}}
