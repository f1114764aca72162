"""The error hierarchy of EmbodiedSkills.

Everything a user can trigger derives from :class:`EskError`:

- :class:`ConfigError` — a composed config (or a compiled loop) is invalid. Carries the config key path,
  the offending value and a hint; the CLI prints it as one line and exits 2.
- :class:`RegistryError` — a name that is not registered (a :class:`ConfigError` with a "did you mean").
- :class:`SkillFailure` — raised *by a skill* to report an expected failure with a typed code; the runtime
  maps it through the skill contract's failure mapping into explicit evidence.
- :class:`InfraFailure` — raised by an environment or a remote component when the infrastructure broke
  (physics diverged, a server is down). Recorded apart from agent failures everywhere.
- :class:`ChunkRejected` — an action chunk failed ``R_act``; never reaches the simulator.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import Any


class EskError(Exception):
    """Base class of every error EmbodiedSkills raises on purpose."""


class ConfigError(EskError):
    """An invalid config: says where (key path), what (value) and what to do (hint)."""

    def __init__(self, path: str, message: str, *, value: Any = None, hint: str = "") -> None:
        self.path = path
        self.message = message
        self.value = value
        self.hint = hint
        super().__init__(self.one_line())

    def __reduce__(self) -> tuple[object, ...]:
        # picklable, so an error raised in a launcher's worker process reaches the parent intact
        return (_rebuild_config_error, (type(self), self.path, self.message, self.value, self.hint))

    def one_line(self) -> str:
        """The error as the CLI prints it: a single line."""
        where = f"{self.path}: " if self.path else ""
        text = f"{where}{self.message}"
        if self.hint:
            text += f"; {self.hint}"
        return " ".join(text.split())


def _rebuild_config_error(cls: type[ConfigError], path: str, message: str, value: Any, hint: str) -> ConfigError:
    return cls(path, message, value=value, hint=hint)


class ConfigErrors(ConfigError):
    """Every problem of one config file at once (the CLI prints one line each); behaves as the first."""

    def __init__(self, errors: Iterable[ConfigError]) -> None:
        self.errors = list(errors)
        first = self.errors[0]
        super().__init__(first.path, first.message, value=first.value, hint=first.hint)

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self.errors,))

    def lines(self) -> list[str]:
        """One line per problem."""
        return [e.one_line() for e in self.errors]


def raise_all(errors: list[ConfigError]) -> None:
    """Raise nothing, the one error, or a :class:`ConfigErrors` holding them all."""
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise ConfigErrors(errors)


class RegistryError(ConfigError):
    """A name that nothing registered, with the closest registered names as a suggestion."""


def did_you_mean(name: str, choices: Iterable[str]) -> str:
    """Return a "did you mean 'x'?" hint for ``name`` among ``choices`` (empty when nothing is close)."""
    close = difflib.get_close_matches(str(name), sorted(choices), n=1, cutoff=0.6)
    return f"did you mean '{close[0]}'?" if close else ""


def unknown_name(path: str, kind: str, name: str, choices: Iterable[str]) -> RegistryError:
    """Build the standard error for an unknown name, listing what is available."""
    choices = sorted(choices)
    hint = did_you_mean(name, choices)
    listing = ", ".join(choices) if len(choices) <= 12 else ", ".join(choices[:12]) + ", …"
    hint = f"{hint} " if hint else ""
    return RegistryError(path, f"unknown {kind} '{name}'", value=name, hint=f"{hint}known: {listing}")


class SkillFailure(EskError):
    """An expected failure inside a skill, named by a code the skill contract maps (``failures:``)."""

    def __init__(self, code: str, message: str = "", **evidence: Any) -> None:
        self.code = code
        self.message = message
        self.evidence = evidence
        super().__init__(f"{code}: {message}" if message else code)

    def __reduce__(self) -> tuple[object, ...]:
        return (_rebuild_failure, (type(self), self.code, self.message, self.evidence))


def _rebuild_failure(cls: type[SkillFailure], code: str, message: str, evidence: dict[str, Any]) -> SkillFailure:
    if cls is ChunkRejected:
        return ChunkRejected(evidence.get("block_code", code), message)
    return cls(code, message, **evidence)


class InfraFailure(SkillFailure):
    """The infrastructure failed (physics divergence, a server down): not the agent's fault."""

    def __init__(self, code: str, message: str = "", **evidence: Any) -> None:
        super().__init__(code, message, **evidence)


class ChunkRejected(SkillFailure):
    """An action chunk failed the runtime's validity check ``R_act``; nothing was executed."""

    def __init__(self, block_code: str, message: str = "", **evidence: Any) -> None:
        self.block_code = block_code
        super().__init__("chunk_rejected", message or block_code, block_code=block_code, **evidence)


class ContractViolation(EskError):
    """A skill read or wrote outside its contract, wrote a value of the wrong type, or skipped a postcondition."""
