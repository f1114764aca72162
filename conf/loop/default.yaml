# The default AgentLoop: the paper's six phases (§3.3), skill contracts (§3.2), automatic invalidation,
# guards (§3.4), bounded chunks (§3.5) and verifier routes (§3.6) — all declared here, compiled by `esk check`.
#
# Reads: a plain name must exist and be fresh; {kind: {fresh: false}} must exist; `optional:` is read if present.
# Requirements (requires/exit): a plain name must be fresh; {predicate: {args}} names a registered predicate.
name: default
start: observe

artifacts:
  observation:      {type: observation, volatile: true, doc: "sensor reading stamped with its env step; stale once a chunk runs"}
  grounding:        {type: mapping, depends_on: [observation], doc: "plan names bound to scene entities"}
  world_state:      {type: mapping, depends_on: [observation, grounding], doc: "grounded entities' features, and what was first seen"}
  plan:             {type: plan, doc: "ordered subgoals with statuses"}
  subgoal:          {type: subgoal, depends_on: [plan], doc: "the active subgoal"}
  readiness:        {type: readiness, depends_on: [subgoal, observation], doc: "preflight report"}
  action_chunk:     {type: action_chunk, depends_on: [subgoal, observation], doc: "a bounded command sequence, checked by R_act"}
  execution_report: {type: execution_report, depends_on: [action_chunk], doc: "what executing the chunk did"}
  verification:     {type: verification, depends_on: [execution_report, observation], doc: "the verifier's judgement and route"}
  failure:          {type: failure, doc: "the latest failure evidence (the runtime writes every failure here)"}
  recovery:         {type: recovery, depends_on: [failure], doc: "the strategy recovery chose for that failure"}

skills:
  capture_observation:
    fn: capture_observation
    doc: read every sensor now
    writes: [observation]
  ground_objects:
    fn: ground_objects
    doc: bind every name the plan mentions to a scene entity
    reads: [observation]
    writes: [grounding]
    failures:
      grounding_failed: {route: abort, doc: "the scene lacks an entity the task names"}
  update_world_state:
    fn: update_world_state
    reads: [observation, grounding]
    optional: [world_state]
    writes: [world_state]
  build_plan:
    fn: build_plan
    optional: [observation]
    writes: [plan]
    failures:
      planner_unavailable: {infra: true, route: abort}
      empty_plan: {route: abort}
  select_subgoal:
    fn: select_subgoal
    reads: [plan]
    writes: [subgoal]
    requires: [{has_pending_subgoal: {}}]
  check_readiness:
    fn: check_readiness
    doc: robot state, subgoal grounded, time left, actor available
    reads: [subgoal, observation]
    writes: [readiness]
    failures:
      actor_unavailable: {infra: true, route: recover}
      subgoal_unknown: {route: replan}
      time_exhausted: {doc: "the episode's time is up; the loop ends by itself"}
      robot_state_invalid: {route: reobserve}
      physics_diverged: {infra: true, route: abort, doc: "joints faster than a robot can move: the simulation broke"}
  execute_chunk:
    fn: execute_chunk
    doc: one bounded chunk from the actor, validated by R_act before the simulator sees it
    reads: [subgoal, observation, readiness]
    optional: [plan, world_state]   # world_state: what the loop remembers (a cue's zone, a start place) reaches the actor
    writes: [action_chunk, execution_report]
    requires: [{readiness_passed: {}}]
    chunk: {max_horizon: 32}
    params: {conditioning: subgoal}   # subgoal | task (the no_subtask ablation); horizon: from the actor
    failures:
      chunk_rejected: {route: recover}
      actor_unavailable: {infra: true, route: recover}
      physics_diverged: {infra: true, route: abort}
      skill_exception: {infra: true, route: recover, doc: "the actor (or the skill) crashed"}
  verify_progress:
    fn: verify_progress
    doc: judge the active subgoal from evidence captured after the chunk
    reads: [subgoal, observation, {execution_report: {fresh: false}}]
    optional: [plan]
    writes: [verification]
    routes: [advance, continue, reobserve, replan, recover, finish]
    failures:
      verifier_unavailable: {infra: true, route: recover}
      skill_exception: {infra: true, route: recover, doc: "the verifier (or the skill) crashed"}
  recover:
    fn: recover
    doc: failure code -> strategy -> re-entry route
    reads: [plan, subgoal, failure]
    optional: [verification]
    writes: [recovery]
    routes: [retry, regrasp, replan, reobserve, skip, abort]
    params:
      strategies:
        object_dropped: regrasp     # re-do approach..lift of the object, then the interrupted subgoal
        no_progress: retry
        unreachable: abort          # the target is out of the arm's reach: no retry gets there
        budget_exhausted: retry
        chunk_rejected: retry
        actor_unavailable: retry
        default: retry
      regrasp_from: approach

phases:
  observe:   {skills: [capture_observation, ground_objects, update_world_state], exit: [observation, grounding, world_state]}
  plan:      {skills: [build_plan, select_subgoal], exit: [plan, subgoal]}
  preflight: {skills: [capture_observation, check_readiness], exit: [{readiness_passed: {}}]}
  execute:   {skills: [execute_chunk], exit: [execution_report]}
  verify:    {skills: [capture_observation, verify_progress], exit: [verification], next: null}
  recover:   {skills: [recover], exit: [recovery], next: null}

routes:                              # verifier and recovery outcomes -> where the loop goes
  advance:   {to: preflight, effect: next_subgoal}             # the subgoal is done: next one (finish after the last)
  continue:  {to: preflight, budget: chunks_per_subgoal, on_exhausted: recover}   # same subgoal, another chunk
  reobserve: {to: observe, budget: reobserves, on_exhausted: recover}
  replan:    {to: plan, effect: discard_plan, budget: replans, on_exhausted: abort}
  recover:   {to: recover, budget: recoveries, on_exhausted: abort}
  finish:    {to: FINISH, effect: complete_subgoal}           # the last subgoal is done
  retry:     {to: preflight, effect: retry_subgoal}            # same subgoal, fresh chunk budget
  regrasp:   {to: preflight, effect: insert_subgoals}
  skip:      {to: preflight, effect: skip_subgoal}
  abort:     {to: ABORT}

finish: {from: all}                  # G_finish: the paper's gate accepts FinishRun in every phase
budgets: {steps: 800, chunks_per_subgoal: 6, recoveries: 4, replans: 2, reobserves: 3}
context: {history: 12, errors: 3}
roles:                               # which names above play the roles the generic runtime knows about
  plan: plan                         # progress (subgoals done) is read from this artifact's statuses
  subgoal: subgoal                   # the chunk budget counts chunks per version of this artifact
  failure: failure                   # the runtime writes every failure here (recovery depends on it)
  chunk_budget: chunks_per_subgoal   # the budget that counts chunks, not route uses
  recovery_phase: recover            # entries of this phase count as recoveries
