# The primary config of every `esk` verb. Groups: loop, task, env, scheduler, actor, verifier, planner,
# ablation (and +experiment presets). Override any key on the command line: `esk run task=place_brick run.episodes=5`.
defaults:
  - loop: default
  - task: lift_brick
  - env: dm_control
  - scheduler: rule
  - actor: expert
  - verifier: oracle
  - planner: template
  - calibration: null
  - ablation: full
  - override hydra/launcher: local    # sweeps (-m) use every core (joblib); hydra/launcher=basic runs them one by one
  - override hydra/job_logging: esk   # INFO lines to the run dir's esk.log, only warnings to the console
  - _self_

seed: 0            # episode i uses seed + i
fork: null        # TRACE@STEP: start every episode from the physics state a trace saved at env step STEP
faults: []         # fault injection, e.g. [{kind: nan_chunk, at_chunk: 2}] (see engine/faults.py)

run:
  episodes: 1
  progress: null   # rich live display; null: only when stdout is a terminal
  resume: true     # a rerun in the same run dir skips episodes it already has
  strict: false    # true: a skill's unmapped Python exception (TypeError, KeyError…) fails the run instead of becoming an infra failure
  trace:
    enabled: true
    values: true   # store artifact values (observations, chunks) for training, not only summaries
    inline_max: 4  # arrays with more elements go to the binary sidecar <trace>.arrays

graph:
  format: mermaid  # mermaid | dot | svg | png | json
  out: null
  overlay: null    # a run or sweep dir: label transitions with visit counts from its traces
  plan: false      # draw the task's plan (subgoals, the phases each passes through) beside the machine

serve:             # `esk serve actor=expert|learned`: our actor behind the OpenPI websocket protocol
  host: 127.0.0.1  # loopback unless you mean it (0.0.0.0 listens on every interface)
  port: 8000       # 0: any free port (printed)
  api_key_env: null  # name of an environment variable holding the API key clients must send
  max_frame_mb: 64   # larger frames are refused

collect:           # `esk collect actor=learned actor.checkpoint=… collect.teacher=expert`: DAgger (learning/dagger.py)
  teacher: null    # an actor whose chunks label the states the run's actor reaches (null: the actor's own chunks are the labels)
  teacher_share: 0.5  # the chance each executed chunk is the teacher's (only those frames are labels)

report:
  dir: null        # `esk report DIR` sets it
  out: null        # default: DIR/report
  pages: 20        # episode viewer pages (HTML) to write
  plots: true

hydra:
  output_subdir: null  # esk writes .hydra/ itself, once the config is valid (a rejected run overwrites nothing)
  job:
    name: esk
    chdir: false
    config:
      override_dirname:
        exclude_keys: [run.episodes, run.progress, run.resume, hydra.launcher.n_jobs, hydra.launcher.batch_size]  # so a resumed sweep finds its dirs
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}   # give a fixed dir to resume an interrupted sweep
    subdir: ${esk_dirname:${hydra.job.override_dirname}}   # one path component, shortened when long (engine/app/rundir.py)
  help:
    app_name: esk
    header: "esk — EmbodiedSkills: a guarded, YAML-declared agent loop over low-level policies"
    footer: "Docs: README.md. Exit codes: 0 ok, 1 failure, 2 invalid config or override."
