# The default sweep launcher: joblib on every core of this machine (hydra/launcher=basic: one at a time).
# Hydra's joblib launcher, each job given the config the main process composed (hydra_plugins/esk_launcher).
defaults:
  - joblib
_target_: hydra_plugins.esk_launcher.composed_joblib.ComposedJoblibLauncher
n_jobs: -1
