# Sweeps on a Slurm cluster (pip install -e '.[slurm]'): hydra/launcher=slurm hydra.launcher.partition=NAME
# One job per sweep point; each job runs its episodes on one node's cores. Adjust to your cluster.
defaults:
  - submitit_slurm
timeout_min: 120
cpus_per_task: 2
mem_gb: 8
nodes: 1
tasks_per_node: 1
array_parallelism: 64
setup: ["export MUJOCO_GL=egl"]
