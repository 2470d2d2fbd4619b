# Slurm through hydra-submitit-launcher (experiments/paper.py launch.launcher=slurm): one
# single-core job per member. Site settings are given on the command line, e.g.
#   python experiments/paper.py experiment=size_effect scale=full launch.launcher=slurm \
#       hydra.launcher.partition=compute hydra.launcher.account=myproject
# timeout_min must cover the longest member (the command prints each member's predicted
# time; a member that hits it is resumed by running the same command again).
defaults:
  - submitit_slurm

timeout_min: 2880
cpus_per_task: 1
tasks_per_node: 1
nodes: 1
mem_gb: 4
array_parallelism: 256
setup:
  - export NUMBA_NUM_THREADS=1
