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

from hydra.errors import ConfigCompositionException, HydraException, MissingConfigException, OverrideParseException, SearchPathException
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
    missing_dir = re.match(r"Additional config directory '(.*)' not found", str(ex))
    if isinstance(ex, SearchPathException) and missing_dir:
        return ConfigError(
            "--config-dir",
            f"no such directory '{missing_dir.group(1)}'",
            value=missing_dir.group(1),
            hint="give an existing config dir (it holds group folders such as task/)",
        )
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
        return [str(k) for k in node]  # type: ignore[union-attr]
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
        config_error = _config_error_in(ex)
        if config_error is not None:
            die(EXIT_CONFIG, *(f"esk: config error: {e.one_line()}" for e in getattr(config_error, "errors", None) or (config_error,)))
        trace = sys.modules.get("engine.record.trace")  # not imported here: it needs numpy
        if trace is not None and isinstance(ex, trace.TraceError):
            die(EXIT_CONFIG, f"esk: bad input: {ex}")
        translated = config_error_from_hydra(ex)
        if translated is not None:
            die(EXIT_CONFIG, f"esk: config error: {translated.one_line()}")
        if isinstance(ex, EskError | HydraException):
            die(1, f"esk: error: {ex}")
        die(1, f"esk: internal error: {type(ex).__name__}: {ex} (set ESK_DEBUG=1 for the traceback)")


def _config_error_in(ex: BaseException) -> ConfigError | None:
    """The ConfigError ``ex`` is or was raised from (Hydra wraps what its loaders raise)."""
    seen: set[int] = set()
    node: BaseException | None = ex
    while node is not None and id(node) not in seen:
        if isinstance(node, ConfigError):
            return node
        seen.add(id(node))
        node = node.__cause__ or node.__context__
    return None


def _job_return_value(self: Any) -> Any:
    """``JobReturn.return_value`` without Hydra's extra "Error executing job" line (we print our own)."""
    from hydra.core.utils import JobStatus

    if self.status == JobStatus.COMPLETED:
        return self._return_value
    raise self._return_value


def _compose_once() -> None:
    """Hydra composes the config twice per run (once to read ``hydra.mode``, once to run): compose once.

    Without a sweep override the first composition is made in RUN mode, kept, and handed to the run that
    follows with the same config name and overrides (Hydra adds ``hydra.mode=RUN`` to them); a sweep (or a preset that sets ``hydra.mode``) composes
    as Hydra does.
    """
    from hydra._internal.hydra import Hydra
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.types import RunMode

    if getattr(Hydra, "_esk_compose_once", False):
        return
    get_mode, compose_config = Hydra.get_mode, Hydra.compose_config

    def once_get_mode(self: Any, config_name: str | None, overrides: list[str]) -> Any:
        self._esk_cached = None
        try:
            sweep = any(o.is_sweep_override() for o in OverridesParser.create().parse_overrides(overrides))
        except Exception:  # noqa: BLE001 - a bad override: Hydra's own path reports it
            sweep = True
        if sweep:
            return get_mode(self, config_name, overrides)
        try:
            cfg = compose_config(self, config_name=config_name, overrides=overrides, run_mode=RunMode.RUN)
        except Exception:  # noqa: BLE001 - as Hydra's get_mode: the run's own composition raises it again
            return None
        self._esk_cached = (config_name, [o for o in overrides if o != "hydra.mode=RUN"], cfg)
        return cfg.hydra.mode

    def once_compose_config(
        self: Any, config_name: str | None, overrides: list[str], run_mode: Any, with_log_configuration: bool = False, **kw: Any
    ) -> Any:
        cached, self._esk_cached = getattr(self, "_esk_cached", None), None
        if (
            cached is not None
            and run_mode == RunMode.RUN
            and cached[0] == config_name
            and [o for o in overrides if o != "hydra.mode=RUN"] == cached[1]
            and cached[2].hydra.mode in (None, RunMode.RUN)
        ):
            cfg = cached[2]
            if with_log_configuration:
                from hydra.core.utils import configure_log

                configure_log(cfg.hydra.hydra_logging, cfg.hydra.verbose)
            return cfg
        return compose_config(
            self, config_name=config_name, overrides=overrides, run_mode=run_mode, with_log_configuration=with_log_configuration, **kw
        )

    Hydra.get_mode = once_get_mode  # type: ignore[method-assign]
    Hydra.compose_config = once_compose_config  # type: ignore[method-assign]
    Hydra._esk_compose_once = True  # type: ignore[attr-defined]


def install() -> None:
    """Route Hydra's error reporting through :func:`run_and_report` (pinned to hydra-core 1.3); compose once."""
    from engine.app import config_guard, rundir

    config_guard.install()
    rundir.register_resolver()
    _compose_once()
    import hydra._internal.hydra as hydra_core
    import hydra._internal.utils as hydra_utils
    from hydra.core.utils import JobReturn

    hydra_utils.run_and_report = run_and_report
    hydra_core.run_and_report = run_and_report  # type: ignore[attr-defined]
    JobReturn.return_value = property(_job_return_value, JobReturn.return_value.fset)  # type: ignore[method-assign, assignment]
