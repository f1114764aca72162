# The default loop plus one user skill: `settle_check` (registered in my_skills.py) runs in the verify
# phase, and verify_progress now requires its fresh `motion` report. Only what changes is written here.
defaults:
  - default
  - _self_

name: with_settle
artifacts:
  motion: {depends_on: [observation], doc: "how fast the objects still move"}
skills:
  settle_check:
    fn: settle_check
    reads: [observation]
    writes: [motion]
    payload:
      threshold: {type: float, min: 0.0, doc: "m/s below which the scene counts as settled"}
    params: {threshold: 0.05}
  verify_progress:
    requires: [motion]
phases:
  verify: {skills: [capture_observation, settle_check, verify_progress]}
