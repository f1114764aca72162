"""`esk schema task|loop`: the reference is generated from the models and registries, and the docs pages
are that output (regenerate: `esk schema task > docs/task-format.md`, `esk schema loop > docs/loop-format.md`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from engine.app.schema import reference
from tests.helpers import esk

DOCS = Path(__file__).resolve().parents[2] / "docs"


@pytest.mark.parametrize("what", ["task", "loop"])
def test_the_docs_page_is_in_sync_with_the_models(what: str) -> None:
    page = DOCS / f"{what}-format.md"
    assert page.read_text(encoding="utf-8") == reference(what), f"{page} is stale: run `esk schema {what} > docs/{what}-format.md`"


def test_the_task_reference_names_every_field_verb_predicate_and_shape() -> None:
    from engine.registry import PLAN_VERBS
    from envs import physical, predicates
    from envs.task_spec import ExpertSpec, PropSpec, TaskSpec

    text = reference("task")
    for model in (TaskSpec, PropSpec, ExpertSpec):
        for name in model.model_fields:
            assert f"| `{name}` |" in text, name
    for name in (*PLAN_VERBS, *predicates.PREDICATE_DOCS, *physical.SIZE_DOCS):
        assert f"| `{name}` |" in text, name
    assert "`near: {object, to, within: 0.05}`" in text  # within has a default: the reference says so


def test_every_loop_field_has_a_meaning() -> None:
    text = reference("loop")
    rows = [line for line in text.splitlines() if line.startswith("| `")]
    assert rows and all(not line.rstrip().endswith("|  |") for line in rows), [r for r in rows if r.rstrip().endswith("|  |")]
    assert "| `verify_progress` |" in text and "| `next_subgoal` |" in text


def test_schema_on_the_terminal_and_a_wrong_format() -> None:
    code, out, _ = esk("schema", "loop")
    assert code == 0 and out.startswith("# Loop format reference")
    code, _, err = esk("schema", "tsk")
    assert code == 2 and err == "esk: config error: schema.what: unknown format 'tsk'; did you mean 'task'? formats: task, loop\n"


@pytest.mark.parametrize("width", [80, 200])
def test_check_contract_table_shows_every_name_in_full(width: int) -> None:
    from rich.console import Console

    from engine.report.tables import contract_tables
    from tests.helpers import validated

    c = validated().compiled
    console = Console(width=width, record=True, file=open("/dev/null", "w"))  # noqa: SIM115
    for table in contract_tables(c, width):
        console.print(table)
    text = console.export_text()
    assert "…" not in text and max(len(line) for line in text.splitlines()) <= width
    for name in (*c.skills, *c.routes, *c.order):
        assert name in text, name
