"""``esk VERB [hydra overrides]`` — every verb is a Hydra app (``--cfg job``, ``--help``, ``-m`` work).

- ``esk check``: compose, validate, compile; print the contract table. Exit 0, or 2 with one line.
- ``esk graph graph.format=mermaid|dot|svg|png|json graph.out=PATH [graph.overlay=RUN_OR_SWEEP_DIR]``
- ``esk run [run.episodes=N] [seed=S] [task=NAME] …``: episodes into the Hydra run dir.
- ``esk report DIR``: a run or sweep dir → report.md, report.json, plots, episode viewer pages.
"""

from __future__ import annotations

import os
import re
import sys
import time
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from rich.console import Console
from rich.markup import escape

from engine.app.config import Validated, validate_config
from engine.app.hydra_errors import EXIT_CONFIG, die, install
from engine.errors import ConfigError, EskError, did_you_mean
from engine.plugins import load_all
from engine.registry import ENVS

CONFIG = {"version_base": "1.3", "config_path": "pkg://conf", "config_name": "config"}
#: check and graph write nothing into a run dir
_QUIET = ["hydra.run.dir=.", "hydra.output_subdir=null", "hydra/job_logging=none", "hydra/hydra_logging=none"]

USAGE = """usage: esk VERB [overrides...]

verbs:
  check   compose, validate and compile the config; print the skill contracts
  graph   export the compiled phase machine (graph.format=mermaid|dot|svg|png|json graph.out=PATH)
  run     run run.episodes episodes (episode i uses seed+i) into a Hydra run dir
  report  aggregate a run or sweep dir into tables, plots and episode pages: esk report DIR [DIR…] (several: side by side)

Every verb is a Hydra app: `esk run --help`, `esk run --cfg job`, `esk run -m task=a,b seed=0,1`.
"""


def resolve(cfg: DictConfig) -> tuple[Validated, dict[str, Any]]:
    """The composed config as a resolved dict, validated end to end."""
    load_all()  # again: launcher workers (joblib, submitit, ray) start in fresh processes
    resolved = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(resolved, dict)  # a primary config is always a mapping
    return validate_config(resolved), resolved


#: Keys whose (literal) values are secrets too, wherever they are (``scheduler.api_key=…`` on the command line).
SECRET_KEYS = frozenset({"api_key", "apikey", "token", "password", "secret"})


def secrets_of(cfg: DictConfig) -> tuple[list[str], list[str]]:
    """(key paths, values) of the config's secrets — ``${oc.env:…}`` values and literal values of
    :data:`SECRET_KEYS` keys: never copied into outputs."""
    raw = OmegaConf.to_container(cfg, resolve=False)
    paths: list[str] = []
    stack: list[tuple[str, Any]] = [("", raw)]
    while stack:
        path, node = stack.pop()
        if isinstance(node, dict):
            stack += [(f"{path}.{k}" if path else str(k), v) for k, v in node.items()]
        elif isinstance(node, list):
            stack += [(f"{path}[{i}]", v) for i, v in enumerate(node)]
        elif isinstance(node, str) and ("oc.env" in node or (node and path.rsplit(".", 1)[-1].lower() in SECRET_KEYS)):
            paths.append(path)
    values = [str(OmegaConf.select(cfg, p)) for p in paths]
    return paths, [v for v in values if len(v) >= MIN_SECRET]


#: Shorter ``${oc.env:…}`` values are redacted only at their own key (as substrings they would mangle outputs).
MIN_SECRET = 6


@hydra.main(**CONFIG)
def check_app(cfg: DictConfig) -> None:
    """``esk check``."""
    from engine.report.tables import contract_tables

    t0 = time.perf_counter()
    v, _ = resolve(cfg)
    ms = (time.perf_counter() - t0) * 1000
    console = wide_console()
    for table in contract_tables(v.compiled, console.width):
        console.print(table)
    notes = ENVS.entry(v.app.env.name).meta.get("task_notes")  # what the env flags about the task without refusing it
    for line in notes(v.task) if notes else ():
        console.print(f"[yellow]note[/]: {line}", soft_wrap=True)
    c = v.compiled
    console.print(
        f"[green]ok[/]: loop '{c.spec.name}' — {len(c.order)} phases, {len(c.skills)} skills, {len(c.routes)} routes, "
        f"{len(c.edges)} transitions; task '{v.app.task.get('name', '?')}' on env '{v.app.env.name}'; validated and compiled in {ms:.0f} ms",
        soft_wrap=True,
    )


@hydra.main(**CONFIG)
def graph_app(cfg: DictConfig) -> None:
    """``esk graph``."""
    from engine.report import graph as g

    v, _ = resolve(cfg)
    spec = v.app.graph
    if spec.overlay and not Path(spec.overlay).is_dir():
        raise ConfigError(
            "graph.overlay", f"no such run or sweep dir '{spec.overlay}'", value=spec.overlay, hint="give a dir that `esk run` wrote"
        )
    overlay = g.overlay_from_traces(g.find_traces(spec.overlay)) if spec.overlay else None
    plan = g.task_plan(v.app.task) if spec.plan else None
    fmt = spec.format.value
    if fmt in ("svg", "png"):
        out = Path(spec.out or f"graph.{fmt}")
        g.render(g.to_dot(v.compiled, overlay, plan), out, fmt)
        print(f"wrote {out}")
        return
    text = {"mermaid": g.to_mermaid, "dot": g.to_dot, "json": g.to_json}[fmt](v.compiled, overlay, plan)
    if spec.out:
        Path(spec.out).write_text(text, encoding="utf-8")
        print(f"wrote {spec.out}")
    else:
        sys.stdout.write(text)


@hydra.main(**CONFIG)
def run_app(cfg: DictConfig) -> float:
    """``esk run``: validate, claim the run dir (one config, one writer), then write and run."""
    from engine.app.progress import RunProgress, summary_table
    from engine.app.runner import open_run_dir, run_episodes

    v, resolved = resolve(cfg)
    out = Path(HydraConfig.get().runtime.output_dir)
    run_dir = open_run_dir(v, resolved, out)  # refuses another config or a second writer: nothing written yet
    paths, secrets = secrets_of(cfg)
    _die_with_parent()
    _write_hydra_files(cfg, out, secrets)
    _write_config(resolved, paths, secrets, out / "config.yaml")
    console = wide_console()
    live = v.app.run.progress if v.app.run.progress is not None else console.is_terminal
    n = v.app.run.episodes
    task, ablation = escape(str(v.app.task.get("name"))), escape(str(v.app.ablation.get("name", "full")))
    console.print(
        f"esk run: task [bold]{task}[/] ({v.app.env.name}), {n} episode(s) from seed {v.app.seed}, ablation {ablation} → {escape(str(out))}"
    )
    with RunProgress(n, console, live) as progress:
        summary = run_episodes(v, resolved, out, observers=[progress], on_episode=progress.episode_done, run_dir=run_dir, redact=secrets)
    console.print(summary_table(summary))
    console.print(f"summary: {out / 'summary.json'}", markup=False)
    return float(summary["success_rate"])


def _write_hydra_files(cfg: DictConfig, out: Path, secrets: list[str]) -> None:
    """What Hydra writes into ``.hydra/`` (its own writing is off: it happens before esk validates), secrets redacted."""
    from hydra.core.utils import _save_config

    hydra_cfg = HydraConfig.get()
    subdir = out / ".hydra"
    _save_config(cfg, "config.yaml", subdir)
    _save_config(OmegaConf.create({"hydra": hydra_cfg}), "hydra.yaml", subdir)
    _save_config(hydra_cfg.overrides.task, "overrides.yaml", subdir)
    from engine.record.trace import REDACTED

    for name in ("config.yaml", "hydra.yaml", "overrides.yaml"):
        path = subdir / name
        if secrets and path.exists():
            text = path.read_text(encoding="utf-8")
            for secret in secrets:
                text = text.replace(secret, REDACTED)
            path.write_text(text, encoding="utf-8")


def _write_config(resolved: dict[str, Any], paths: list[str], secrets: list[str], path: Path) -> None:
    """The resolved config, ``${oc.env:…}`` values replaced by ``<redacted>``."""
    from engine.record.trace import REDACTED

    node = OmegaConf.create(resolved)
    for key in paths:
        if OmegaConf.select(node, key) is not None:
            OmegaConf.update(node, key, REDACTED, force_add=True)
    text = OmegaConf.to_yaml(node)
    for secret in secrets:
        text = text.replace(secret, REDACTED)
    path.write_text(text, encoding="utf-8")


def _die_with_parent() -> None:
    """In a sweep worker (joblib, submitit), exit when the esk process that launched it is gone.

    Killing only a sweep's main process (what the OOM killer does) would otherwise leave workers writing
    while a resume starts; the run dir lock refuses such a second writer as well.
    """
    import os
    import threading

    main_pid = os.environ.get(MAIN_PID)
    if main_pid is None or int(main_pid) == os.getpid() or getattr(_die_with_parent, "started", False):
        return
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.2)
        os._exit(3)  # the parent died: stop writing now (the lock goes with the process)

    threading.Thread(target=watch, name="esk-parent-watch", daemon=True).start()
    _die_with_parent.started = True  # type: ignore[attr-defined]


#: Environment variable naming the pid of the ``esk`` process a sweep worker belongs to.
MAIN_PID = "ESK_MAIN_PID"


def wide_console() -> Console:
    """A console; when stdout is no terminal (logs, CI) tables get 140 columns instead of 80."""
    console = Console()
    return console if console.is_terminal else Console(width=140)


@hydra.main(**CONFIG)
def report_app(cfg: DictConfig) -> None:
    """``esk report DIR``."""
    from engine.report.writer import write_report

    v, _ = resolve(cfg)
    for root in v.app.report.dirs():  # none given: write_report says so
        _check_report_dir(root)
    write_report(v.app.report, wide_console())


def _check_report_dir(root: str) -> None:
    """A run or sweep dir with readable summaries, or a ConfigError naming the dir or the file."""
    import json

    if not Path(root).is_dir():
        raise ConfigError(
            "report.dir",
            f"'{root}' is not a directory",
            value=root,
            hint="give the run or sweep dir of `esk run` (it holds summary.json files)",
        )
    from engine.report.report import find_summaries

    try:
        found = find_summaries(root)
    except EskError:
        raise ConfigError(
            "report.dir", f"'{root}' holds no summary.json", value=root, hint="give the run or sweep dir of `esk run`"
        ) from None
    for path in found:
        try:
            data = json.loads(path.read_bytes().decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as e:
            raise ConfigError(
                str(path),
                f"not a readable summary ({type(e).__name__}: {str(e).splitlines()[0]})",
                hint="rerun `esk run` into that dir to rewrite it, or remove the file",
            ) from None
        if (
            not isinstance(data, dict)
            or not isinstance(data.get("episodes"), list)
            or not all(isinstance(r, dict) for r in data["episodes"])
        ):
            raise ConfigError(
                str(path),
                "not a summary of `esk run` (no list of episode rows)",
                hint="rerun `esk run` into that dir to rewrite it, or remove the file",
            )


VERBS: dict[str, Any] = {"check": check_app, "graph": graph_app, "run": run_app, "report": report_app}
#: Verbs of other packages (``esk train``, ``esk serve``…) arrive as ``module:function`` entry points of this
#: group, so the engine names no upper layer; the function is a Hydra app built with :data:`CONFIG`.
VERB_GROUP = "embodiedskills.commands"


def verbs() -> dict[str, Any]:
    """Built-in verbs, then those of installed packages (loaded only when called)."""
    from importlib.metadata import entry_points

    out: dict[str, Any] = dict(VERBS)
    for ep in entry_points(group=VERB_GROUP):
        out.setdefault(ep.name, ep)
    return out


#: Hydra's flags that take a value (``--config-dir DIR``); ``--info`` takes one only from its choices.
_VALUE_FLAGS = {
    "--config-dir",
    "-cd",
    "--config-path",
    "-cp",
    "--config-name",
    "-cn",
    "--cfg",
    "-c",
    "--package",
    "-p",
    "--experimental-rerun",
}
_INFO_VALUES = {"all", "config", "defaults", "defaults-tree", "plugins", "searchpath"}


def split_args(args: list[str]) -> tuple[list[str], list[str]]:
    """Separate Hydra's flags (with their values) from overrides: argparse needs the flags first."""
    flags: list[str] = []
    overrides: list[str] = []
    i = 0
    while i < len(args):
        arg = args[i]
        if not arg.startswith("-"):
            overrides.append(arg)
        else:
            flags.append(arg)
            nxt = args[i + 1] if i + 1 < len(args) else None
            if nxt is not None and (arg in _VALUE_FLAGS or (arg in ("--info", "-i") and nxt in _INFO_VALUES)):
                flags.append(nxt)
                i += 1
        i += 1
    return flags, overrides


def _quoted(value: str) -> str:
    """A value single-quoted for a Hydra override (``,``, ``=`` or spaces in a path stay in it). Hydra unescapes
    backslashes only before a quote: those are doubled, and the quote escaped."""
    body = re.sub(r"(\\*)'", lambda m: m.group(1) * 2 + "\\'", value)
    trailing = len(body) - len(body.rstrip("\\"))
    return "'" + body + "\\" * trailing + "'"


def main(argv: list[str] | None = None) -> None:
    """Console entry point."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help", "help"):
        sys.stdout.write(USAGE)
        sys.exit(0 if args else EXIT_CONFIG)
    verb, rest = args[0], args[1:]
    table = verbs()
    if verb not in table:
        hint = did_you_mean(verb, table)
        die(EXIT_CONFIG, f"esk: unknown verb '{verb}'{'; ' + hint if hint else ''}; verbs: {', '.join(table)}")
    os.environ[MAIN_PID] = str(os.getpid())
    install()
    try:
        load_all()
    except EskError as e:
        die(EXIT_CONFIG, f"esk: config error: {e}")
    flags, overrides = split_args(rest)
    if "--experimental-rerun" in flags:
        die(
            EXIT_CONFIG,
            "esk: --experimental-rerun is not supported: it unpickles a file; rerun with the run's overrides (.hydra/overrides.yaml)",
        )
    positional = {"report": "report.dir", "replay": "+replay.trace", "schema": "+schema.what"}.get(verb)
    if positional and overrides and "=" not in overrides[0]:
        overrides = [f"{positional}={overrides[0]}", *overrides[1:]]  # esk report DIR, esk replay TRACE
        given = [o for o in overrides[1:] if "=" not in o] if verb == "report" else []
        if given:  # esk report A B: side by side
            dirs = [overrides[0].split("=", 1)[1], *given]
            overrides = [f"report.dir=[{','.join(map(_quoted, dirs))}]", *(o for o in overrides[1:] if "=" in o)]
    quiet = _QUIET if verb in ("check", "graph", "report", "replay", "schema") else []
    if quiet and not {"-m", "--multirun"} & set(flags):
        quiet = [*quiet, "hydra.mode=RUN"]  # a preset's sweep is not checked point by point unless -m asks
    sys.argv = [f"esk-{verb}", *flags, *quiet, *overrides]
    app = table[verb]
    (app if verb in VERBS else app.load())()
