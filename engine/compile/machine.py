"""The phase machine: the compiled phase graph as a ``transitions`` state machine.

This is the only module that imports ``transitions``. One state per phase plus the terminal pseudo-phases,
one trigger per kind of move (``advance``, ``route_<name>``, ``finish``), and ``auto_transitions`` off so no
``to_<state>()`` can bypass a guard. The compiler builds it and reads the runtime's dispatch table
``(phase, trigger) -> destination`` off it: the per-decision path looks moves up in that table (the guards
have already held) instead of paying for a ``transitions`` trigger each time.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from typing import Any

from transitions import Machine

from engine.errors import EskError

# transitions logs every state change at INFO; under Hydra's job logging that floods run logs.
logging.getLogger("transitions").setLevel(logging.WARNING)


def build_machine(states: Sequence[str], start: str, edges: Iterable[Any]) -> Machine:
    """A ``transitions.Machine`` with one transition per compiled edge (``.trigger``, ``.source``, ``.dest``)."""
    machine = Machine(model=None, states=list(states), initial=start, auto_transitions=False, ignore_invalid_triggers=False, queued=False)
    for edge in edges:
        machine.add_transition(edge.trigger, edge.source, edge.dest)
    return machine


def dispatch_table(machine: Machine) -> dict[tuple[str, str], str]:
    """``(phase, trigger) -> destination`` for every transition of ``machine``; raise if a move is ambiguous."""
    table: dict[tuple[str, str], str] = {}
    for trigger, event in machine.events.items():
        for source, transitions in event.transitions.items():
            dests = {t.dest for t in transitions}
            if len(dests) != 1:
                raise EskError(f"trigger '{trigger}' from '{source}' leads to {sorted(dests)}: the compiled graph is ambiguous")
            table[(source, trigger)] = dests.pop()
    return table
