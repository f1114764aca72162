# Sweeps on a Ray cluster (pip install -e '.[ray]', ~430 MB): hydra/launcher=ray_cluster
# With no address it starts a local Ray; point ray.init.address at your cluster's head to use it.
defaults:
  - ray
ray:
  init:
    address: null
  remote:
    num_cpus: 1
