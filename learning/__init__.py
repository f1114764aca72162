"""Datasets from runs, training and the learned actor (imports torch; the engine never imports this package).

- :mod:`learning.record` — wrappers that record every live ``ActRequest`` and every executed step;
- :mod:`learning.collect` — ``esk collect``: the loop with the expert, recorded into a run dir;
- :mod:`learning.lerobot` — the LeRobotDataset v3.0 layout, written and read with pyarrow and av;
- :mod:`learning.build` — ``esk dataset build RUN_DIR... out=DIR``;
- :mod:`learning.features` — what the features actor computes from a request (numpy only);
- :mod:`learning.train` — ``esk train learner=actor data=DIR``;
- :mod:`learning.actor` — ``actor=learned actor.checkpoint=PATH``.
"""
