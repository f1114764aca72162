# A different phase set built from the same registered skills: sense → plan → act → check (→ recover).
# Preflight is folded into `act` (readiness is re-checked before every chunk, inside the same phase);
# no reobserve or replan routes. `esk run loop=compact`. Shows that phases are declared, not built in.
name: compact
start: sense

artifacts:
  observation:      {type: observation, volatile: true}
  grounding:        {type: mapping, depends_on: [observation]}
  world_state:      {type: mapping, depends_on: [observation, grounding]}
  plan:             {type: plan}
  subgoal:          {type: subgoal, depends_on: [plan]}
  readiness:        {type: readiness, depends_on: [subgoal, observation]}
  action_chunk:     {type: action_chunk, depends_on: [subgoal, observation]}
  execution_report: {type: execution_report, depends_on: [action_chunk]}
  verification:     {type: verification, depends_on: [execution_report, observation]}
  failure:          {type: failure}
  recovery:         {type: recovery, depends_on: [failure]}

skills:
  capture_observation: {fn: capture_observation, writes: [observation]}
  ground_objects:      {fn: ground_objects, reads: [observation], writes: [grounding], failures: {grounding_failed: {route: abort}}}
  update_world_state:  {fn: update_world_state, reads: [observation, grounding], optional: [world_state], writes: [world_state]}
  build_plan:          {fn: build_plan, optional: [observation], writes: [plan], failures: {empty_plan: {route: abort}}}
  select_subgoal:      {fn: select_subgoal, reads: [plan], writes: [subgoal], requires: [{has_pending_subgoal: {}}]}
  check_readiness:
    fn: check_readiness
    reads: [subgoal, observation]
    writes: [readiness]
    failures: {actor_unavailable: {infra: true, route: recover}, subgoal_unknown: {route: abort}, physics_diverged: {infra: true, route: abort}}
  execute_chunk:
    fn: execute_chunk
    reads: [subgoal, observation, readiness]
    optional: [plan, world_state]
    writes: [action_chunk, execution_report]
    requires: [{readiness_passed: {}}]
    chunk: {max_horizon: 32}
    failures:
      chunk_rejected: {route: recover}
      actor_unavailable: {infra: true, route: recover, doc: "a remote actor's server is down, slow or speaking garbage"}
      physics_diverged: {infra: true, route: abort}
      skill_exception: {infra: true, route: recover}
  verify_progress:
    fn: verify_progress
    reads: [subgoal, observation, {execution_report: {fresh: false}}]
    optional: [plan]
    writes: [verification]
    routes: [advance, continue, recover, finish]
  recover:
    fn: recover
    reads: [plan, subgoal, failure]
    writes: [recovery]
    routes: [retry, regrasp, abort]
    params: {strategies: {object_dropped: regrasp, default: retry}, regrasp_from: approach}

phases:
  sense:   {skills: [capture_observation, ground_objects, update_world_state], exit: [observation, grounding, world_state]}
  plan:    {skills: [build_plan, select_subgoal], exit: [plan, subgoal]}
  act:     {skills: [check_readiness, execute_chunk], exit: [execution_report]}
  check:   {skills: [capture_observation, verify_progress], exit: [verification], next: null}
  recover: {skills: [recover], exit: [recovery], next: null}

routes:
  advance:  {to: act, effect: next_subgoal}
  continue: {to: act, budget: chunks_per_subgoal, on_exhausted: recover}
  recover:  {to: recover, budget: recoveries, on_exhausted: abort}
  finish:   {to: FINISH, effect: complete_subgoal}
  retry:    {to: act, effect: retry_subgoal}
  regrasp:  {to: act, effect: insert_subgoals}
  abort:    {to: ABORT}

finish: {from: [check, recover]}
budgets: {steps: 800, chunks_per_subgoal: 6, recoveries: 4}
roles:                               # which names above play the roles the generic runtime knows about
  plan: plan                         # progress (subgoals done) is read from this artifact's statuses
  subgoal: subgoal                   # the chunk budget counts chunks per version of this artifact
  failure: failure                   # the runtime writes every failure here (recovery depends on it)
  chunk_budget: chunks_per_subgoal   # the budget that counts chunks, not route uses
  recovery_phase: recover            # entries of this phase count as recoveries
