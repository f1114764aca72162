"""A schema for the ``params`` of each fault kind, so a typo in a fault is an exit 2 at ``esk check``.

Chunk and observation faults are the runtime's (their params are declared here); physical faults are the
env's: an env registration lists its models as ``fault_params={kind: Model}`` (see ``envs/registration.py``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from engine.errors import ConfigError, did_you_mean


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class NoParams(_Params):
    """This fault takes no parameters."""


class LongChunkParams(_Params):
    """``long_chunk``: the chunk is stretched to ``horizon`` steps."""

    horizon: int = Field(1000, ge=1)


class OutOfBoundsParams(_Params):
    """``out_of_bounds_chunk``: every action is scaled by ``scale`` (and shifted by 1)."""

    scale: float = 1e3


#: Runtime faults and their params.
RUNTIME_FAULT_PARAMS: dict[str, type[BaseModel]] = {
    "nan_chunk": NoParams,
    "inf_chunk": NoParams,
    "wrong_shape_chunk": NoParams,
    "empty_chunk": NoParams,
    "long_chunk": LongChunkParams,
    "out_of_bounds_chunk": OutOfBoundsParams,
    "stale_observation": NoParams,
}


def fault_param_errors(faults: list[Any], env_models: Mapping[str, type[BaseModel]]) -> list[ConfigError]:
    """One error per bad ``faults[i].params`` key or value (kinds without a model are not checked)."""
    models = {**RUNTIME_FAULT_PARAMS, **env_models}
    out: list[ConfigError] = []
    for i, fault in enumerate(faults):
        kind = fault.kind.value
        model = models.get(kind)
        if model is None:
            continue
        try:
            model.model_validate(fault.params)
        except ValidationError as e:
            for err in e.errors():
                key = ".".join(str(p) for p in err["loc"])
                path = f"faults[{i}].params.{key}" if key else f"faults[{i}].params"
                if err["type"] == "extra_forbidden":
                    known = list(model.model_fields)
                    hint = did_you_mean(key, known)
                    listing = f"'{kind}' takes: {', '.join(known)}" if known else f"'{kind}' takes no params"
                    out.append(ConfigError(path, "unknown fault param", value=key, hint=" ".join(x for x in (hint, listing) if x)))
                elif err["type"] == "missing":
                    out.append(ConfigError(path, "required key is missing", hint=f"'{kind}' takes: {', '.join(model.model_fields)}"))
                else:
                    out.append(ConfigError(path, err["msg"], value=err.get("input")))
    return out
