"""Settings of the remote components (pydantic; validating a config that names them imports no network library)."""

from __future__ import annotations

import os
from enum import Enum

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, PositiveInt


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Transport(_Params):
    """Timeouts, bounded retries with exponential backoff, and the API key (prefer ``api_key_env``)."""

    timeout_s: PositiveFloat = Field(10.0, description="seconds to wait for one reply")
    connect_timeout_s: PositiveFloat = Field(3.0, description="seconds to connect (and read the handshake)")
    retries: int = Field(2, ge=0, le=10, description="extra attempts after a transport failure")
    backoff_s: float = Field(0.25, ge=0, description="wait before the first retry; doubles each retry")
    api_key: str | None = Field(None, description="API key (lands in the run dir's config.yaml: prefer api_key_env)")
    api_key_env: str | None = Field(None, description="name of an environment variable holding the API key")

    def key(self) -> str | None:
        """The API key, from the environment variable if one is named."""
        if self.api_key_env:
            return os.environ.get(self.api_key_env) or None
        return self.api_key


class Prompt(str, Enum):
    """What an actor's language prompt says."""

    subgoal = "subgoal"  # the active subgoal's text (the instruction when the actor is task-conditioned)
    instruction = "instruction"


class ObservationMap(_Params):
    """How our observation becomes an OpenPI observation (LIBERO keys by default)."""

    images: dict[str, str] = Field(
        {"observation/image": "front_close"}, description="OpenPI key: our camera name (missing cameras are left out)"
    )
    image_size: PositiveInt | None = Field(224, description="square size images are resized to (null: as captured)")
    state: str | None = Field("observation/state", description="key of the state vector (null: no state)")
    state_features: list[str] | None = Field(None, description="feature names concatenated into the state, in order (null: all, sorted)")
    prompt: str = Field("prompt", description="key of the language prompt")
    extra: dict[str, str] = Field({}, description="our observation key: OpenPI key, sent unchanged")


class ActionMap(_Params):
    """How the reply's actions become our chunk."""

    key: str = Field("actions", description="reply key holding the (H, D) action array")
    dims: list[int] | None = Field(None, description="columns of the reply that form our action, in order (null: all)")


class OpenPIParams(Transport):
    """``actor=openpi``: a policy server speaking the OpenPI websocket protocol."""

    host: str = "127.0.0.1"
    port: int | None = Field(8000, ge=1, le=65535)
    horizon: PositiveInt = Field(16, description="actions per chunk (the reply is cut to this)")
    prompt: Prompt = Prompt.subgoal
    observation: ObservationMap = ObservationMap()
    action: ActionMap = ActionMap()
    health_path: str | None = Field("/healthz", description="HTTP path checked before connecting (null: skip)")
    send_world: bool | None = Field(None, description="send privileged state as esk/world (null: when the server's metadata asks)")
    send_observation: bool | None = Field(None, description="send our raw observation as esk/observation (null: when the server asks)")
    max_frame_mb: PositiveFloat = Field(64, description="larger replies are refused")


class Structured(str, Enum):
    """How the JSON schema reaches the server."""

    response_format = "response_format"  # OpenAI: response_format {type: json_schema}
    structured_outputs = "structured_outputs"  # vLLM: structured_outputs {json: schema}
    none = "none"  # schema only in the prompt


class VLMParams(Transport):
    """An OpenAI-compatible chat endpoint (vLLM, …) behind a scheduler, planner or verifier."""

    base_url: str = Field("http://127.0.0.1:8001/v1", description="the API root (…/v1)")
    model: str = Field("Qwen/Qwen3-VL-8B-Instruct", description="model name sent with every request")
    structured: Structured = Structured.response_format
    images: bool = Field(True, description="attach the latest camera images (when the observation has any)")
    max_tokens: PositiveInt = 256
    temperature: float = Field(0.0, ge=0)
    max_bad_replies: PositiveInt = Field(3, description="consecutive unusable replies before the component gives up (infra failure)")
    max_reply_mb: PositiveFloat = Field(4, description="larger HTTP bodies are refused")
    timeout_s: PositiveFloat = Field(30.0, description="seconds to wait for one reply")


class VLMPlannerParams(VLMParams):
    """``planner=vlm``."""

    template_hint: bool = Field(True, description="show the task's plan template as a reference plan")
    verbs: list[str] | None = Field(None, description="subgoal verbs allowed (null: those of the plan template)")


class VLMVerifierParams(VLMParams):
    """``verifier=vlm``."""

    failures: list[str] = Field(["object_dropped", "no_progress"], description="failure codes the verifier may report")
