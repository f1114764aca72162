"""The phase machine: the compiled phase graph as a ``transitions`` state machine.

This is the only module that imports ``transitions``. One state per phase plus the terminal pseudo-phases,
one trigger per kind of move (``advance``, ``route_<name>``, ``finish``), ``auto_transitions`` off so no
``to_<state>()`` can bypass a guard, and each trigger's condition wired to its guard.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from transitions import Machine

from engine.compile.compiled import CompiledLoop
from engine.errors import EskError


# transitions logs every state change at INFO; under Hydra's job logging that floods run logs.
logging.getLogger("transitions").setLevel(logging.WARNING)


class _Model:
    """The object whose ``state`` the machine drives (triggers are bound to it)."""

    state: str


class PhaseMachine:
    """Wraps a ``transitions.Machine`` built from a compiled loop's edges."""

    def __init__(self, compiled: CompiledLoop, conditions: dict[str, Callable[[], bool]] | None = None) -> None:
        conditions = conditions or {}
        self.model = _Model()
        self.machine = Machine(
            model=self.model,
            states=list(compiled.states),
            initial=compiled.start,
            auto_transitions=False,
            ignore_invalid_triggers=False,
            queued=False,
        )
        self._triggers: dict[str, set[str]] = {}
        for edge in compiled.edges:
            cond = conditions.get(edge.trigger)
            self.machine.add_transition(edge.trigger, edge.source, edge.dest, conditions=[cond] if cond else [])
            self._triggers.setdefault(edge.source, set()).add(edge.trigger)
        self.start = compiled.start

    @property
    def state(self) -> str:
        """The current phase (or terminal pseudo-phase)."""
        return self.model.state

    def reset(self) -> None:
        """Back to the start phase for a new episode."""
        self.machine.set_state(self.start)

    def fire(self, trigger: str) -> bool:
        """Fire ``trigger``; True if the transition happened, False if its condition refused it."""
        if trigger not in self._triggers.get(self.model.state, ()):
            raise EskError(f"no transition '{trigger}' from phase '{self.model.state}' (compiled graph and runtime disagree)")
        return bool(self.model.trigger(trigger))  # type: ignore[attr-defined]

    def triggers(self) -> list[str]:
        """Triggers defined from the current state."""
        return sorted(self._triggers.get(self.model.state, ()))
