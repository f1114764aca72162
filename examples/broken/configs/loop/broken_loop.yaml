# A deliberately broken loop: execute_chunk requires the verifier's verdict, which only the verify phase,
# *after* execute, produces — so on the first pass through execute the skill could never run and every
# episode would end stuck. `esk check` refuses it with one line naming the key path and what to do, exit 2:
#   esk check --config-dir examples/broken/configs loop=broken_loop
defaults:
  - default
  - _self_

name: broken_loop
skills:
  execute_chunk:
    reads: [subgoal, observation, readiness, verification]
