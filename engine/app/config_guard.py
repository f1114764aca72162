"""What a config file may do, checked as Hydra loads it: YAML only names registered things.

Hydra lets any config file reach anything: a task file with ``# @package _global_`` can set
``hydra.callbacks`` (Hydra then imports and calls what it names) or a logging handler class, and a
409-byte file of nested aliases expands to a billion nodes. :func:`install` wraps Hydra's loader so that,
before a file is parsed for real:

- it is at most :data:`MAX_BYTES`, UTF-8, valid YAML without duplicate keys, and expands to at most
  :data:`MAX_NODES` nodes (aliases counted as expanded);
- a file of a group reaches only its group's key: the global package is open to the preset groups
  (:data:`GLOBAL_GROUPS`), and under ``hydra`` they may set only :data:`PRESET_HYDRA_KEYS`;
- ``hydra.callbacks``, ``hydra.searchpath`` and logging come only from the command line or the primary config;
- a ``_target_`` outside Hydra's own groups is refused, and inside them it must name a Hydra plugin.

Every refusal is a :class:`~engine.errors.ConfigError` naming the file.

A sweep composes each point twice in its main process (Hydra's sweeper checks the batch, then the basic
launcher, or esk's joblib launcher, composes every job again), so whole compositions are cached too: by
their arguments (:func:`_composition_key`), and used only while a fingerprint of every config file the
composition could have read (:func:`_fingerprint`) is unchanged.
"""

from __future__ import annotations

import copy
import dataclasses
import os
import pickle
import zlib
from typing import Any

import yaml

from engine.errors import ConfigError

#: Largest config file accepted (the shipped ones are under 8 KiB).
MAX_BYTES = 256 * 1024
#: Most YAML nodes a file may expand to, aliases expanded (the default loop has about 700).
MAX_NODES = 20_000
#: Groups whose files are presets over the whole config (``# @package _global_`` is their point).
GLOBAL_GROUPS = ("experiment", "ablation", "calibration")
#: What a preset may set under ``hydra``: how the sweep runs, never what Hydra imports.
PRESET_HYDRA_KEYS = ("mode", "sweep", "sweeper.params", "run", "job.name")
#: Hydra groups a user's config dir may add files to (their ``_target_`` must still name a plugin).
USER_HYDRA_GROUPS = ("hydra/launcher", "hydra/sweeper")
#: Modules a ``_target_`` in Hydra's own groups may come from.
TARGET_PREFIXES = ("hydra_plugins.", "hydra._internal.core_plugins.")

_installed = False
#: Files already loaded in this process, by source, name and content: a sweep composes its config once per
#: job (and Hydra's sweeper once more to validate the batch), and parsing the YAML was half of each composition.
_loaded: dict[tuple[str, str, bytes], Any] = {}
#: Whole compositions made in this process: key (:func:`_composition_key`) → (fingerprint of the config
#: files, the environment variables Hydra copied, the composed config pickled: each hit unpickles its own copy).
_composed: dict[tuple[Any, ...], tuple[tuple[Any, ...], tuple[tuple[str, str | None], ...], bytes]] = {}
#: Most compositions kept (about 50 KB each): a sweep of more points composes the rest as Hydra does.
MAX_COMPOSED = 4096
#: Most files a config source may hold for its compositions to be cached (each hit looks at every one).
MAX_SOURCE_FILES = 2000


def check_text(data: bytes, where: str) -> str:
    """The text of a config file, or a ConfigError naming ``where`` (size, encoding, syntax, bombs)."""
    if len(data) > MAX_BYTES:
        raise ConfigError(where, f"config file too large (over {MAX_BYTES // 1024} KiB)", hint="split it, or keep data out of config files")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(
            where, f"not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start})", hint="save the file as UTF-8"
        ) from None
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as e:
        raise ConfigError(where + _mark(e), f"YAML syntax error: {getattr(e, 'problem', None) or str(e).splitlines()[0]}") from None
    except RecursionError:
        raise ConfigError(where, "YAML nested too deeply") from None
    if root is not None:
        _check_nodes(root, where)
    return text


def _mark(e: yaml.YAMLError) -> str:
    mark = getattr(e, "problem_mark", None)
    return f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""


def _check_nodes(root: yaml.Node, where: str) -> None:
    """Duplicate keys, and the expanded size (memoised per node, so an alias bomb is counted, not expanded)."""
    sizes: dict[int, int] = {}
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        if id(node) in sizes:
            continue
        children = _children(node)
        if not done:
            if isinstance(node, yaml.MappingNode):
                _no_duplicates(node, where)
            stack.append((node, True))
            stack.extend((c, False) for c in children if id(c) not in sizes)
            continue
        total = 1 + sum(sizes.get(id(c), 1) for c in children)
        if total > MAX_NODES:
            raise ConfigError(
                where,
                f"YAML expands to more than {MAX_NODES:,} nodes (aliases of aliases?)",
                hint="write the values out instead of nesting aliases",
            )
        sizes[id(node)] = total


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _no_duplicates(node: yaml.MappingNode, where: str) -> None:
    seen: set[str] = set()
    for key, _ in node.value:
        if isinstance(key, yaml.ScalarNode) and key.tag != "tag:yaml.org,2002:merge":
            if key.value in seen:
                raise ConfigError(
                    f"{where}:{key.start_mark.line + 1}", f"duplicate key '{key.value}'", value=key.value, hint="keep one of them"
                )
            seen.add(key.value)


# ---------------------------------------------------------------- what a loaded file may reach


def check_reach(config_path: str, primary: bool, trusted: bool, placed: dict[str, Any], where: str) -> None:
    """Refuse a non-primary file that reaches further than its group (``placed``: its content where it lands).

    ``trusted``: the file is Hydra's own, a plugin's or this package's (not from a user's config dir).
    """
    if primary or config_path == "hydra/config":
        return
    group = config_path.rsplit("/", 1)[0] if "/" in config_path else ""
    if group == "hydra" or group.startswith("hydra/"):
        if trusted:
            return
        if group not in USER_HYDRA_GROUPS:
            raise ConfigError(
                where,
                f"a config dir may not add files to '{group}'",
                hint=f"only to {', '.join(USER_HYDRA_GROUPS)}; logging and callbacks belong in the primary config",
            )
        _targets(placed, where, allowed=True)
        return
    _targets(placed, where, allowed=False)
    root = group.split("/")[0]
    beyond = [k for k in placed if k != root]
    if beyond and root not in GLOBAL_GROUPS:
        raise ConfigError(
            where,
            f"a file of group '{group}' may only set '{root}.*', not '{beyond[0]}'",
            hint="drop the '# @package' line; presets over the whole config belong in experiment/",
        )
    for key in _leaf_paths(placed.get("hydra"), "hydra"):
        if not any(key == f"hydra.{k}" or key.startswith(f"hydra.{k}.") for k in PRESET_HYDRA_KEYS):
            allowed = ", ".join(f"hydra.{k}" for k in PRESET_HYDRA_KEYS)
            raise ConfigError(
                where,
                f"a preset may not set '{key}'",
                hint=f"presets may set {allowed}; callbacks, search paths and logging come from the command line or the primary config",
            )


def _leaf_paths(node: Any, prefix: str) -> list[str]:
    if node is None:
        return []
    if isinstance(node, dict) and node:
        return [p for k, v in node.items() for p in _leaf_paths(v, f"{prefix}.{k}") or [f"{prefix}.{k}"]]
    return [prefix]


def _targets(node: Any, where: str, *, allowed: bool, path: str = "") -> None:
    """``_target_`` keys: refused outside Hydra's groups; inside them, limited to Hydra plugins."""
    if isinstance(node, dict):
        for k, v in node.items():
            key = f"{path}.{k}" if path else str(k)
            if k != "_target_":
                _targets(v, where, allowed=allowed, path=key)
            elif not allowed:
                raise ConfigError(
                    f"{where}: {key}",
                    "YAML names registered things; '_target_' is not accepted",
                    value=v,
                    hint="use a registered name (e.g. name: expert)",
                )
            elif not str(v).startswith(TARGET_PREFIXES):
                raise ConfigError(
                    f"{where}: {key}",
                    f"'_target_: {v}' is not a Hydra plugin",
                    value=v,
                    hint=f"targets must start with {' or '.join(TARGET_PREFIXES)}",
                )
    elif isinstance(node, list):
        for i, item in enumerate(node):
            _targets(item, where, allowed=allowed, path=f"{path}[{i}]")


def refuse_targets(data: Any, path: str = "") -> None:
    """A composed, resolved config (a plain dict) holds no ``_target_`` outside ``hydra``."""
    if isinstance(data, dict):
        for k, v in data.items():
            key = f"{path}.{k}" if path else str(k)
            if k == "_target_":
                raise ConfigError(
                    key,
                    "YAML names registered things; '_target_' is not accepted",
                    value=v,
                    hint="use a registered name (e.g. name: expert)",
                )
            if key != "hydra":
                refuse_targets(v, key)
    elif isinstance(data, list):
        for i, v in enumerate(data):
            refuse_targets(v, f"{path}[{i}]")


# ---------------------------------------------------------------- wiring into Hydra


def install() -> None:
    """Wrap Hydra's config sources and loader (pinned to hydra-core 1.3); idempotent."""
    global _installed
    if _installed:
        return
    from hydra._internal.config_loader_impl import ConfigLoaderImpl
    from hydra._internal.sources_registry import SourcesRegistry
    from hydra.core.plugins import Plugins

    Plugins.instance()  # plugin discovery imports the config sources anew: patch the classes it registered
    FileConfigSource = SourcesRegistry.instance().types["file"]
    ImportlibResourcesConfigSource = SourcesRegistry.instance().types["pkg"]

    file_load = FileConfigSource.load_config
    pkg_load = ImportlibResourcesConfigSource.load_config
    single = ConfigLoaderImpl._load_single_config

    def load_file(self: Any, config_path: str) -> Any:
        full = os.path.realpath(os.path.join(self.path, self._normalize_file_name(config_path)))
        if not os.path.isfile(full):
            return file_load(self, config_path)
        with open(full, "rb") as f:
            data = f.read(MAX_BYTES + 1)
        return _cached(("file:" + self.path, config_path, data), _shown(full), lambda: file_load(self, config_path))

    def load_pkg(self: Any, config_path: str) -> Any:
        from importlib import resources

        name = self._normalize_file_name(config_path)
        res = resources.files(self.path).joinpath(name)
        if not res.is_file():
            return pkg_load(self, config_path)
        where = f"{self.path.replace('.', '/')}/{name}"
        return _cached(("pkg:" + self.path, config_path, res.read_bytes()), where, lambda: pkg_load(self, config_path))

    def load_single(self: Any, default: Any, repo: Any) -> Any:
        from omegaconf import OmegaConf

        res = single(self, default, repo)
        scheme, _, root = str(res.path or "").partition("://")
        trusted = scheme == "structured" or res.provider in ("hydra", "main")
        where = _shown(os.path.join(root.replace(".", "/") if scheme == "pkg" else root, f"{default.config_path}.yaml"))
        placed = OmegaConf.to_container(res.config, resolve=False) if OmegaConf.is_config(res.config) else {}
        check_reach(str(default.config_path), bool(default.primary), trusted, placed if isinstance(placed, dict) else {}, where)
        return res

    load_configuration = ConfigLoaderImpl.load_configuration

    def load_config_checked(
        self: Any,
        config_name: str | None,
        overrides: list[str],
        run_mode: Any,
        from_shell: bool = True,
        validate_sweep_overrides: bool = True,
    ) -> Any:
        from hydra.errors import HydraException
        from omegaconf.errors import OmegaConfBaseException

        key = _composition_key(self, config_name, overrides, run_mode, from_shell, validate_sweep_overrides)
        hit = _composed.get(key)
        if hit is not None and all(os.environ.get(k) == v for k, v in hit[1]):
            cfg = pickle.loads(hit[2])
            if _fingerprint(cfg) == hit[0]:
                cfg._metadata.resolver_cache.clear()  # ${now:...} and the like resolve anew, as in a fresh composition
                return cfg
        try:
            cfg = load_configuration(self, config_name, overrides, run_mode, from_shell, validate_sweep_overrides)
        except (ConfigError, HydraException, OmegaConfBaseException):
            raise
        except Exception as e:
            raise ConfigError("", f"cannot compose the config: {str(e).splitlines()[0] if str(e) else type(e).__name__}") from e
        _remember(key, cfg)
        return cfg

    ConfigLoaderImpl.load_configuration = load_config_checked  # type: ignore[method-assign]
    FileConfigSource.load_config = load_file  # type: ignore[method-assign]
    ImportlibResourcesConfigSource.load_config = load_pkg  # type: ignore[method-assign]
    ConfigLoaderImpl._load_single_config = load_single  # type: ignore[method-assign]
    _installed = True


def _cached(key: tuple[str, str, bytes], where: str, load: Any) -> Any:
    """Hydra's load of one file, checked and parsed once per content; each caller gets its own copy to mutate."""
    res = _loaded.get(key)
    if res is None:
        check_text(key[2], where)
        res = _loaded[key] = load()
    return dataclasses.replace(res, config=_copy(res.config))


def _copy(cfg: Any) -> Any:
    """A deep copy of an OmegaConf config, through pickle: a third of ``copy.deepcopy``'s time for the same nodes
    (the 16 files of the default composition: 7 ms against 20). One pickle cannot take is deep-copied instead.
    The bytes are this process's own, made a line earlier (as those of :data:`_composed`): nothing read is unpickled."""
    try:
        return pickle.loads(pickle.dumps(cfg, protocol=pickle.HIGHEST_PROTOCOL))
    except (pickle.PicklingError, AttributeError, TypeError):
        return copy.deepcopy(cfg)


def _remember(key: tuple[Any, ...], cfg: Any) -> None:
    """Keep a composition for :data:`_composed` (not one with too many files to check, or one pickle cannot take)."""
    fingerprint = _fingerprint(cfg)
    if fingerprint is None:
        return
    try:
        data = pickle.dumps(cfg, protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, AttributeError, TypeError):
        return
    while len(_composed) >= MAX_COMPOSED:
        _composed.pop(next(iter(_composed)))
    _composed[key] = (fingerprint, tuple((str(k), os.environ.get(str(k))) for k in cfg.hydra.job.env_copy), data)


def _composition_key(self: Any, config_name: str | None, overrides: list[str], *rest: Any) -> tuple[Any, ...]:
    """What a composition depends on besides the files: its arguments, the working dir, the search path, the job name.

    Structured configs (Hydra's ConfigStore) count as fixed: nodes stored under a name already composed are not seen.
    """
    from hydra import version
    from hydra.core.utils import JobRuntime

    job = JobRuntime.instance().conf.get("name")  # Hydra's default for hydra.job.name
    search = tuple((e.provider, e.path) for e in self.config_search_path.get_path())
    return (config_name, tuple(overrides), *(str(r) for r in rest), os.getcwd(), search, job, version.getbase())


def _fingerprint(cfg: Any) -> tuple[Any, ...] | None:
    """(path, mtime_ns, size, inode) of every YAML file (all Hydra reads) under every config source the composition used.

    The sources come from ``hydra.runtime.config_sources``, so dirs added by ``hydra.searchpath`` count; a file
    added, removed, edited or replaced changes it (an edit keeping size and mtime, within the file system's
    timestamp granularity, would not). A source in a zip is fingerprinted by content. About a millisecond for the
    shipped dirs; None (do not cache) for a source of more than :data:`MAX_SOURCE_FILES` files.
    """
    from importlib import resources

    out: list[Any] = []
    for src in cfg.hydra.runtime.config_sources:
        root: Any = src.path
        if src.schema == "pkg":
            try:
                root = resources.files(src.path)
            except (ImportError, TypeError):
                out.append((src.path, None))
                continue
        elif src.schema != "file":
            continue
        files = _files(root)
        if files is None:
            return None
        out.append((src.schema, src.path, *files))
    return tuple(out)


def _files(root: Any) -> list[tuple[Any, ...]] | None:
    if hasattr(root, "_paths"):  # a namespace package: importlib's MultiplexedPath over several dirs
        parts = [_files(p) for p in root._paths]
        return None if None in parts else [f for part in parts for f in part or ()]
    if not isinstance(root, str | os.PathLike):  # a package in a zip
        return [(str(c), zlib.crc32(c.read_bytes())) for c in _walk(root)]
    found = []
    seen = 0
    for top, dirs, names in os.walk(root):
        dirs.sort()
        seen += len(names)
        if seen > MAX_SOURCE_FILES:
            return None
        for name in sorted(n for n in names if n.endswith(".yaml")):
            try:
                st = os.stat(os.path.join(top, name))
            except OSError:
                continue
            found.append((os.path.join(top, name), st.st_mtime_ns, st.st_size, st.st_ino))
    return found


def _walk(node: Any) -> list[Any]:
    if not node.is_dir():
        return [node] if node.name.endswith(".yaml") else []
    return [f for child in sorted(node.iterdir(), key=str) for f in _walk(child)]


def _shown(path: str) -> str:
    """A path as the user knows it: relative to the working dir when inside it."""
    try:
        rel = os.path.relpath(path)
    except ValueError:
        return path
    return rel if not rel.startswith("..") else path
