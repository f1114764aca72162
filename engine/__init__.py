"""EmbodiedSkills' engine: the public API (``from engine import compose, validate_config, run_episodes``).

Names are loaded on first use (PEP 562), so ``import engine`` stays cheap: ``esk check`` imports no
numpy, torch or MuJoCo. Built-in registrations (skills, predicates, components) arrive through the
``embodiedskills.plugins`` entry points the first time a registry-backed function is used.
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name -> module that defines it
_EXPORTS = {
    # config → validate → compile
    "compose": "engine.app.config",
    "validate_config": "engine.app.config",
    "Validated": "engine.app.config",
    "compile_loop": "engine.compile.compiler",
    "CompiledLoop": "engine.compile.compiled",
    # run
    "AgentLoop": "engine.runtime.loop",
    "EpisodeResult": "engine.runtime.loop",
    "build_loop": "engine.app.runner",
    "build_components": "engine.app.runner",
    "run_episodes": "engine.app.runner",
    # decisions and guards
    "RunSkill": "engine.runtime.decisions",
    "AdvanceStage": "engine.runtime.decisions",
    "FinishRun": "engine.runtime.decisions",
    "Blocked": "engine.runtime.decisions",
    "BlockCode": "engine.runtime.decisions",
    "decision_from_dict": "engine.runtime.decisions",
    # value types and component interfaces
    "Subgoal": "engine.types",
    "Plan": "engine.types",
    "ActiveSubgoal": "engine.types",
    "Observation": "engine.types",
    "ActionSpec": "engine.types",
    "ActRequest": "engine.types",
    "VerifyRequest": "engine.types",
    "Verdict": "engine.types",
    "ActReply": "engine.types",
    "ActionChunk": "engine.types",
    "ExecutionReport": "engine.types",
    "Failure": "engine.types",
    "Scheduler": "engine.runtime.components",
    "Actor": "engine.runtime.components",
    "Verifier": "engine.runtime.components",
    "Planner": "engine.runtime.components",
    "EnvAdapter": "engine.runtime.components",
    # registries
    "SKILLS": "engine.registry",
    "ACTORS": "engine.registry",
    "VERIFIERS": "engine.registry",
    "PLANNERS": "engine.registry",
    "SCHEDULERS": "engine.registry",
    "ENVS": "engine.registry",
    "load_all": "engine.plugins",
    # errors
    "EskError": "engine.errors",
    "ConfigError": "engine.errors",
    "SkillFailure": "engine.errors",
    "InfraFailure": "engine.errors",
    # traces
    "read_trace": "engine.record.trace",
    "Trace": "engine.record.trace",
    "TraceWriter": "engine.record.trace",
}

__all__ = [
    "ACTORS",
    "ENVS",
    "PLANNERS",
    "SCHEDULERS",
    "SKILLS",
    "VERIFIERS",
    "ActReply",
    "ActRequest",
    "ActionChunk",
    "ActionSpec",
    "ActiveSubgoal",
    "Actor",
    "AdvanceStage",
    "AgentLoop",
    "BlockCode",
    "Blocked",
    "CompiledLoop",
    "ConfigError",
    "EnvAdapter",
    "EpisodeResult",
    "EskError",
    "ExecutionReport",
    "Failure",
    "FinishRun",
    "InfraFailure",
    "Observation",
    "Plan",
    "Planner",
    "RunSkill",
    "Scheduler",
    "SkillFailure",
    "Subgoal",
    "Trace",
    "TraceWriter",
    "Validated",
    "Verdict",
    "Verifier",
    "VerifyRequest",
    "build_components",
    "build_loop",
    "compile_loop",
    "compose",
    "decision_from_dict",
    "load_all",
    "read_trace",
    "run_episodes",
    "validate_config",
]  # the keys of _EXPORTS (a test checks they agree)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'engine' has no attribute '{name}'")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
