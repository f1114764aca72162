"""esk's Hydra plugins (Hydra finds plugins in the ``hydra_plugins`` namespace): the joblib launcher of ``hydra/launcher=local``."""
