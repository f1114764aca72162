# `esk train learner=actor data=DIR`: train on a dataset written by `esk dataset build`.
defaults:
  - learner: actor
  - _self_
data: null        # the dataset dir
out: null         # default: the Hydra run dir; rerun with the same dir to resume
seed: 0
algo: null        # learner=scheduler: sft (default) or grpo
init: null        # algo=grpo: the SFT checkpoint to start from
progress: null    # rich progress; false: none
hydra:
  job: {name: esk-train, chdir: false}
  run:
    dir: outputs/train/${now:%Y-%m-%d}/${now:%H-%M-%S}
