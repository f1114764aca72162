# A deliberately broken loop: the execute phase lists the verifier's skill. `esk check` must refuse it
# with one line naming the key path and what to do, and exit 2:
#   esk check --config-dir examples/broken/configs loop=broken_loop
defaults:
  - default
  - _self_

name: broken_loop
phases:
  execute: {skills: [execute_chunk, verify_progress]}
