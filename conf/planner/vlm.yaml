# A subgoal plan from a VLM behind an OpenAI-compatible chat endpoint; the reply is a JSON list of subgoals
# using the scene's names and the actor's verbs. planner=vlm planner.base_url=http://host:8001/v1
name: vlm
base_url: http://127.0.0.1:8001/v1
model: Qwen/Qwen3-VL-8B-Instruct
structured: response_format   # response_format (OpenAI) | structured_outputs (vLLM) | none (schema in the prompt)
images: true                  # attach the latest camera images (needs env.vision=true)
max_tokens: 256
temperature: 0.0
max_bad_replies: 3            # unusable replies in a row before the planner gives up (infra)
timeout_s: 30
connect_timeout_s: 3
retries: 2
backoff_s: 0.25
max_reply_mb: 4
api_key: null                 # lands in the run dir's config.yaml; prefer api_key_env
api_key_env: null
template_hint: true           # show the task's plan template as a reference plan
verbs: null                   # subgoal verbs allowed (null: those of the plan template)
