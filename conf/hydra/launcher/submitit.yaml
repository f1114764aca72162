# The submitit launcher on this machine, without a cluster (pip install -e '.[slurm]'): a dry run of the
# Slurm set-up, each sweep point in its own process, logs under the sweep dir's .submitit/.
defaults:
  - submitit_local
timeout_min: 60
cpus_per_task: 1
