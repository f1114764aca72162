# The default sweep launcher: joblib on every core of this machine (hydra/launcher=basic: one at a time).
defaults:
  - joblib
n_jobs: -1
