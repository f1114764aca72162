"""Planners: turn the instruction into ordered subgoals, each with the chunk budget the planner allows it.

A subgoal's ``budget`` is what the loop's chunk budget (the ``chunk_budget`` role) allows on it; ``None`` leaves
the loop's declared budget in force. The template planner takes budgets from a mapping or from the stats file
``esk train learner=planner`` writes (``budgets.json``: chunks per subgoal verb seen in demonstrations).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, PositiveInt

from engine.errors import ConfigError
from engine.lazy import np
from engine.types import Subgoal

#: ``format`` of the budgets file ``esk train learner=planner`` writes.
BUDGETS_FORMAT = "embodiedskills.chunk_budgets"


class TemplateParams(BaseModel):
    """``planner=template [planner.budgets=PATH|{verb: chunks}]``."""

    model_config = ConfigDict(extra="forbid")
    budgets: str | dict[str, PositiveInt] | None = Field(
        None,
        description="chunk budget per subgoal verb (or full subgoal text): a mapping, or the budgets.json `esk train "
        "learner=planner` writes; null: every subgoal gets the loop's chunks_per_subgoal",
    )


def load_budgets(value: str | Mapping[str, int] | None, key: str = "planner.budgets") -> dict[str, int]:
    """Budgets by verb (or subgoal text) from a mapping or a budgets.json path; a bad file is a one-line ConfigError."""
    if value is None:
        return {}
    if isinstance(value, Mapping):
        return {str(k): int(v) for k, v in value.items()}
    path = Path(value)
    if path.is_dir():
        path = path / "budgets.json"
    if not path.is_file():
        raise ConfigError(key, f"no such budgets file: {path}", hint="esk train learner=planner data=RUN_DIR writes OUT/budgets.json")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise ConfigError(str(path), f"budgets file: unreadable ({str(e)[:80]})") from None
    if not isinstance(data, dict) or data.get("format") != BUDGETS_FORMAT or not isinstance(data.get("budgets"), dict):
        raise ConfigError(str(path), f"format: not a {BUDGETS_FORMAT} file", hint="esk train learner=planner writes one")
    out = {str(k): int(v) for k, v in data["budgets"].items()}
    bad = [k for k, v in out.items() if v < 1]
    if bad:
        raise ConfigError(f"{path}:budgets.{bad[0]}", "a chunk budget must be at least 1")
    return out


def budget_for(budgets: Mapping[str, int], text: str) -> int | None:
    """The budget of a subgoal: its full text's entry, else its verb's, else None (the loop's own)."""
    if text in budgets:
        return int(budgets[text])
    verb = text.split()[0].lower() if text.split() else ""
    return int(budgets[verb]) if verb in budgets else None


class TemplatePlanner:
    """The task's own plan template, parsed into subgoals (the paper's task-template planner), with the
    chunk budgets it was given (per verb or subgoal text; estimated from demonstrations by ``esk train
    learner=planner``)."""

    def __init__(self, budgets: Mapping[str, int] | None = None) -> None:
        self.budgets = dict(budgets or {})

    def plan(self, instruction: str, template: Sequence[str], observation: Mapping[str, np.ndarray]) -> list[Subgoal]:
        """Every template line as a subgoal, in order, with its budget."""
        return [Subgoal.parse(t, budget_for(self.budgets, Subgoal.parse(t).text)) for t in template]


def make_template_planner(params: TemplateParams, env: Any) -> TemplatePlanner:
    """The task's plan template as the plan (budgets from ``planner.budgets``)."""
    return TemplatePlanner(load_budgets(params.budgets))
