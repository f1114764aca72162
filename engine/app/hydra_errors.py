"""One-line errors for the CLI: Hydra/OmegaConf composition failures and our ConfigErrors → exit 2.

Hydra prints multi-line messages (and sometimes tracebacks) and exits 1 for every failure. ``esk`` replaces
Hydra's ``run_and_report`` so that any invalid config or override prints a single line naming the key
path, with a "did you mean" where a name is unknown, and exits 2; other failures exit 1 with one line too
(``ESK_DEBUG=1`` or ``HYDRA_FULL_ERROR=1`` shows the traceback instead).
"""

from __future__ import annotations

import os
import re
import sys
from typing import Any, NoReturn

from hydra.errors import ConfigCompositionException, HydraException, MissingConfigException, OverrideParseException
from omegaconf.errors import OmegaConfBaseException

from engine.errors import ConfigError, EskError, did_you_mean

#: Exit status for an invalid config or override.
EXIT_CONFIG = 2


def die(code: int, message: str, *more: str) -> NoReturn:
    """Print one line (per message) to stderr and exit."""
    for line in (message, *more):
        sys.stderr.write(" ".join(line.split()) + "\n")
    sys.stderr.flush()
    sys.exit(code)


def config_error_from_hydra(ex: BaseException) -> ConfigError | None:
    """Translate a Hydra / OmegaConf composition failure into a ConfigError (None if it is not one)."""
    if isinstance(ex, MissingConfigException):
        return _missing_config(ex)
    if isinstance(ex, OverrideParseException):
        first = str(ex).strip().splitlines()[0] if str(ex).strip() else "cannot parse the override"
        return ConfigError("", f"bad override: {first}", hint="write overrides as key=value, e.g. run.episodes=5")
    cause = ex.__cause__ or ex.__context__
    if isinstance(ex, ConfigCompositionException) and isinstance(cause, OmegaConfBaseException):
        return _omegaconf_error(cause, str(ex))
    if isinstance(ex, OmegaConfBaseException):
        return _omegaconf_error(ex, str(ex))
    if isinstance(ex, ConfigCompositionException):
        return ConfigError("", str(ex).strip().splitlines()[0])
    return None


def _missing_config(ex: MissingConfigException) -> ConfigError:
    text = str(ex)
    match = re.search(r"Could not find '([^']+)/([^'/]+)'", text)
    options = list(getattr(ex, "options", None) or [])
    if match:
        group, name = match.group(1), match.group(2)
        hint = did_you_mean(name, options)
        listing = f"available: {', '.join(sorted(options))}" if options else ""
        return ConfigError(group.replace("/", "."), f"unknown option '{name}'", value=name, hint=" ".join(x for x in (hint, listing) if x))
    return ConfigError("", text.strip().splitlines()[0])


def _omegaconf_error(err: OmegaConfBaseException, outer: str) -> ConfigError:
    key = getattr(err, "full_key", None) or ""
    parent = getattr(err, "parent_node", None)
    known = _keys(parent)
    leaf = str(key).split(".")[-1] if key else ""
    if "not in struct" in str(err) or "Could not override" in outer or "Could not append" in outer:
        hint = did_you_mean(leaf, known) if known else ""
        add = f"to add a new key use +{key}=VALUE" if key else ""
        return ConfigError(str(key), "unknown key", value=leaf, hint=" ".join(x for x in (hint, add) if x))
    return ConfigError(str(key), str(err).strip().splitlines()[0])


def _keys(node: Any) -> list[str]:
    try:
        return [str(k) for k in node.keys()]  # type: ignore[union-attr]
    except Exception:  # noqa: BLE001 - any node without keys simply offers no suggestion
        return []


def run_and_report(func: Any) -> Any:
    """Drop-in for Hydra's ``run_and_report`` with esk's exit codes and one-line messages."""
    try:
        return func()
    except SystemExit:
        raise
    except KeyboardInterrupt:
        die(130, "esk: interrupted")
    except Exception as ex:
        if os.environ.get("ESK_DEBUG") or os.environ.get("HYDRA_FULL_ERROR"):
            raise
        if isinstance(ex, ConfigError):
            die(EXIT_CONFIG, *(f"esk: config error: {e.one_line()}" for e in getattr(ex, "errors", None) or (ex,)))
        translated = config_error_from_hydra(ex)
        if translated is not None:
            die(EXIT_CONFIG, f"esk: config error: {translated.one_line()}")
        if isinstance(ex, EskError | HydraException):
            die(1, f"esk: error: {ex}")
        die(1, f"esk: internal error: {type(ex).__name__}: {ex} (set ESK_DEBUG=1 for the traceback)")


def _job_return_value(self: Any) -> Any:
    """``JobReturn.return_value`` without Hydra's extra "Error executing job" line (we print our own)."""
    from hydra.core.utils import JobStatus

    if self.status == JobStatus.COMPLETED:
        return self._return_value
    raise self._return_value


def install() -> None:
    """Route Hydra's error reporting through :func:`run_and_report` (pinned to hydra-core 1.3)."""
    import hydra._internal.hydra as hydra_core
    import hydra._internal.utils as hydra_utils
    from hydra.core.utils import JobReturn

    hydra_utils.run_and_report = run_and_report
    hydra_core.run_and_report = run_and_report  # type: ignore[attr-defined]
    JobReturn.return_value = property(_job_return_value, JobReturn.return_value.fset)  # type: ignore[method-assign, assignment]
