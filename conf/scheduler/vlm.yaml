# Decisions from a VLM behind an OpenAI-compatible chat endpoint (vLLM serving Qwen3-VL, …). The prompt is Ψ;
# the reply must follow a JSON schema of the admissible set. scheduler=vlm scheduler.base_url=http://host:8001/v1
name: vlm
base_url: http://127.0.0.1:8001/v1
model: Qwen/Qwen3-VL-8B-Instruct
structured: response_format   # response_format (OpenAI) | structured_outputs (vLLM) | none (schema in the prompt)
images: true                  # attach the latest camera images (needs env.vision=true)
max_tokens: 256
temperature: 0.0
max_bad_replies: 3            # unusable or inadmissible replies in a row before the episode ends as infra
timeout_s: 30
connect_timeout_s: 3
retries: 2
backoff_s: 0.25
max_reply_mb: 4
api_key: null                 # lands in the run dir's config.yaml; prefer api_key_env
api_key_env: null
