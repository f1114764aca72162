from __future__ import annotations

import pytest

from engine.errors import EskError, RegistryError
from engine.registry import Registry


def test_register_returns_function_unchanged_and_rejects_duplicates() -> None:
    reg: Registry = Registry("thing")

    def f() -> int:
        return 1

    assert reg.register("f")(f) is f
    assert reg.get("f") is f
    with pytest.raises(EskError, match="already registered"):
        reg.register("f")(lambda: 2)


def test_unknown_name_says_did_you_mean_and_where() -> None:
    reg: Registry = Registry("skill")
    reg.register("verify_progress")(lambda: None)
    with pytest.raises(RegistryError) as err:
        reg.get("verify_progres", "loop.skills.v.fn")
    assert (
        err.value.one_line() == "loop.skills.v.fn: unknown skill 'verify_progres'; did you mean 'verify_progress'? known: verify_progress"
    )
