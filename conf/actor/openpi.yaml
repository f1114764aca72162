# A policy server speaking the OpenPI websocket protocol (π0.5 behind openpi's serve_policy.py, or `esk serve`).
# Point it at the server: actor=openpi actor.host=gpu-box actor.port=8000 (API key: actor.api_key_env=NAME).
name: openpi
host: 127.0.0.1
port: 8000
horizon: 16                # actions per chunk (the reply is cut to this)
prompt: subgoal            # subgoal | instruction: what the `prompt` key says
observation:               # LIBERO-style keys
  images: {observation/image: front_close}   # OpenPI key: our camera (needs env.vision=true)
  image_size: 224
  state: observation/state
  state_features: null     # feature names concatenated into the state (null: all, sorted)
  prompt: prompt
  extra: {}                # our key: OpenPI key, sent unchanged
action:
  key: actions
  dims: null               # reply columns forming our action, in order (null: all; must match the env's)
send_world: null           # privileged state for a server that plans on it (null: when the server's metadata asks)
send_observation: null     # our raw observation as esk/observation (null: when the server asks)
health_path: /healthz
timeout_s: 10
connect_timeout_s: 3
retries: 2                 # transport failures retried with backoff 0.25 s, 0.5 s, …
backoff_s: 0.25
max_frame_mb: 64
api_key: null              # lands in the run dir's config.yaml; prefer api_key_env
api_key_env: null
