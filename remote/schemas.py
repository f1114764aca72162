"""JSON schemas a VLM's reply must follow, generated from the compiled contract.

The decision schema offers exactly the admissible set ``A_t``: one option per admissible skill (its name as
an enum, its payload schema from the contract), plus advance and finish when they are admissible. Each
option's description says what the skill writes, so a model (or the test double) can tell which outputs
are missing or stale from Ψ.
"""

from __future__ import annotations

import json
from typing import Any

from engine import AdvanceStage, FinishRun, RunSkill

DECISION, PLAN, VERDICT = "decision", "plan", "verdict"


def _object(properties: dict[str, Any], description: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {"type": "object", "properties": properties, "required": list(properties), "additionalProperties": False}
    if description:
        out["description"] = description
    return out


def decision_schema(compiled: Any, admissible: tuple[Any, ...]) -> dict[str, Any]:
    """``{"decision": one of the admissible decisions}``, with the skills' payload schemas."""
    options, defs = [], {}
    for d in admissible:
        if isinstance(d, RunSkill):
            skill = compiled.skills[d.skill]
            props: dict[str, Any] = {"kind": {"type": "string", "enum": ["run_skill"]}, "skill": {"type": "string", "enum": [d.skill]}}
            if skill.payload_model is not None:
                payload = skill.payload_model.model_json_schema()
                defs.update(payload.pop("$defs", {}))
                props["payload"] = payload
            writes = skill.post or tuple(sorted(skill.writes))
            doc = skill.spec.doc or f"run {d.skill}"
            options.append(_object(props, f"run skill {d.skill}: {doc} (writes {', '.join(writes)})"))
        elif isinstance(d, AdvanceStage):
            options.append(
                _object({"kind": {"type": "string", "enum": ["advance"]}}, "advance to the next phase (its exit evidence holds)")
            )
        elif isinstance(d, FinishRun):
            options.append(_object({"kind": {"type": "string", "enum": ["finish"]}, "reason": {"type": "string"}}, "end the episode"))
    schema = _object({"decision": {"anyOf": options}})
    if defs:
        schema["$defs"] = defs
    return schema


def options_text(schema: dict[str, Any]) -> str:
    """The decision schema's options as prompt lines."""
    lines = []
    for option in schema["properties"]["decision"]["anyOf"]:
        example = {k: v["enum"][0] for k, v in option["properties"].items() if "enum" in v}
        lines.append(f"- {json.dumps(example)}: {option.get('description', '')}")
    return "\n".join(lines)


def plan_schema(verbs: list[str]) -> dict[str, Any]:
    """``{"subgoals": ["VERB OBJECT [PREP TARGET]", …]}`` with the verbs the actor knows."""
    pattern = f"^({'|'.join(sorted(verbs))})( [A-Za-z0-9_]+)*$"
    return _object({"subgoals": {"type": "array", "items": {"type": "string", "pattern": pattern}, "minItems": 1}})


def verdict_schema(routes: tuple[str, ...], failures: list[str]) -> dict[str, Any]:
    """``{"route": …, "done": bool, "failure": code or null}``."""
    return _object(
        {
            "route": {"type": "string", "enum": list(routes)},
            "done": {"type": "boolean"},
            "failure": {"anyOf": [{"type": "string", "enum": list(failures)}, {"type": "null"}]},
        }
    )
