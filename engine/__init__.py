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
    "compose": "engine.config",
    "validate_config": "engine.config",
    "Validated": "engine.config",
    "compile_loop": "engine.compiler",
    "CompiledLoop": "engine.compiled",
    # run
    "AgentLoop": "engine.loop",
    "EpisodeResult": "engine.loop",
    "build_loop": "engine.runner",
    "build_components": "engine.runner",
    "run_episodes": "engine.runner",
    # decisions and guards
    "RunSkill": "engine.decisions",
    "AdvanceStage": "engine.decisions",
    "FinishRun": "engine.decisions",
    "Blocked": "engine.decisions",
    "BlockCode": "engine.decisions",
    "decision_from_dict": "engine.decisions",
    # value types and component interfaces
    "Subgoal": "engine.components",
    "Plan": "engine.components",
    "ActiveSubgoal": "engine.components",
    "Observation": "engine.components",
    "ActionSpec": "engine.components",
    "ActRequest": "engine.components",
    "VerifyRequest": "engine.components",
    "Verdict": "engine.components",
    "Actor": "engine.components",
    "Verifier": "engine.components",
    "Planner": "engine.components",
    "EnvAdapter": "engine.components",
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
    "read_trace": "engine.trace",
    "Trace": "engine.trace",
    "TraceWriter": "engine.trace",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'engine' has no attribute '{name}'")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
