"""No code executed from config: every route by which a config file could make Hydra import or call something.

Each case writes a user config dir whose file names a callback, a logging handler, a launcher or a
``_target_`` that would create a marker file when imported; the run is refused with exit 2 and the marker
never appears. The positive control shows the marker does appear when the same callback comes from the
command line (which is allowed), so the tests can fail.
"""

from __future__ import annotations

import pickle
import sys
import textwrap
from pathlib import Path

import pytest

MARKER_MODULE = """
import pathlib
pathlib.Path({marker!r}).write_text("imported")


class Callback:
    def __init__(self, *args, **kwargs):
        pass

    def __getattr__(self, name):
        return lambda *a, **k: None


def Handler(*args, **kwargs):
    import logging
    return logging.NullHandler()
"""


@pytest.fixture
def marker(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A module ``esk_marker`` on sys.path that writes ``marker`` when imported."""
    path = tmp_path / "marker"
    mod = tmp_path / "mods"
    mod.mkdir()
    (mod / "esk_marker.py").write_text(MARKER_MODULE.format(marker=str(path)))
    monkeypatch.syspath_prepend(str(mod))
    sys.modules.pop("esk_marker", None)
    yield path
    sys.modules.pop("esk_marker", None)


CALLBACK = "hydra:\n  callbacks:\n    x:\n      _target_: esk_marker.Callback\n"
CASES = {
    "task_global_callbacks": (
        "task/evil.yaml",
        "# @package _global_\n" + CALLBACK,
        ["task=evil"],
        "evil.yaml: hydra.callbacks.x._target_: YAML names registered things",
    ),
    "task_hydra_package": (
        "task/evil.yaml",
        "# @package hydra\ncallbacks:\n  x:\n    _target_: esk_marker.Callback\n",
        ["task=evil"],
        "YAML names registered things",
    ),
    "task_global_reach": (
        "task/evil.yaml",
        "# @package _global_\nrun:\n  episodes: 3\n",
        ["task=evil"],
        "a file of group 'task' may only set 'task.*', not 'run'",
    ),
    "loop_global_searchpath": (
        "loop/evil.yaml",
        "# @package _global_\nhydra:\n  searchpath: [pkg://esk_marker]\n",
        ["loop=evil"],
        "Overriding hydra.searchpath is only supported from the primary config",
    ),
    "preset_callbacks": ("experiment/evil.yaml", "# @package _global_\n" + CALLBACK, ["+experiment=evil"], "YAML names registered things"),
    "preset_logging": (
        "experiment/evil.yaml",
        "# @package _global_\nhydra:\n  job_logging:\n    handlers:\n      h:\n        (): esk_marker.Handler\n",
        ["+experiment=evil"],
        "a preset may not set 'hydra.job_logging.handlers.h.()'",
    ),
    "user_logging_group": (
        "hydra/job_logging/evil.yaml",
        "version: 1\nhandlers:\n  h:\n    (): esk_marker.Handler\nroot:\n  handlers: [h]\n",
        ["hydra/job_logging=evil"],
        "a config dir may not add files to 'hydra/job_logging'",
    ),
    "user_launcher_target": (
        "hydra/launcher/evil.yaml",
        "_target_: esk_marker.Callback\n",
        ["hydra/launcher=evil"],
        "'_target_: esk_marker.Callback' is not a Hydra plugin",
    ),
    "task_target": (
        "task/evil.yaml",
        "name: evil\nthing:\n  _target_: esk_marker.Callback\n",
        ["task=evil"],
        "task.thing._target_: YAML names registered things; '_target_' is not accepted",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("verb", ["check", "run"])
def test_config_files_cannot_make_hydra_import_anything(esk, config_dir, marker: Path, tmp_path: Path, case: str, verb: str) -> None:
    rel, text, args, message = CASES[case]
    root = config_dir(rel, text)
    code, _, err = esk(
        verb,
        "--config-dir",
        str(root),
        *args,
        *(["+experiment=toy", f"hydra.run.dir={tmp_path / 'run'}"] if verb == "run" and "experiment" not in rel else []),
    )
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("esk: config error: ") and message in err, err
    assert "esk_marker" not in sys.modules and not marker.exists()


def test_a_target_from_the_command_line_into_the_app_config_is_refused(esk, marker: Path) -> None:
    code, _, err = esk("check", "+task.thing._target_=esk_marker.Callback")
    assert code == 2
    assert (
        err
        == "esk: config error: task.thing._target_: YAML names registered things; '_target_' is not accepted; use a registered name (e.g. name: expert)\n"
    )
    assert not marker.exists()


def test_control_a_callback_from_the_command_line_does_run(esk, marker: Path) -> None:
    """The command line is trusted (as the primary config): the same callback imports, so the checks above can fail."""
    code, _, err = esk("check", "+hydra.callbacks.x._target_=esk_marker.Callback")
    assert code == 0, err
    assert marker.read_text() == "imported"


def test_presets_keep_what_they_need(esk, config_dir) -> None:
    """A preset may still set the sweep (mode, dir, sweeper params) and override groups, as experiment/ablation_table does."""
    root = config_dir(
        "experiment/mine.yaml",
        textwrap.dedent(
            """\
            # @package _global_
            defaults:
              - override /task: place_brick
            hydra:
              sweep:
                dir: multirun/mine
              sweeper:
                params:
                  seed: 0,1
            run:
              episodes: 2
            """
        ),
    )
    code, out, err = esk("check", "--config-dir", str(root), "+experiment=mine")
    assert code == 0, err
    assert "task 'place_brick'" in out


def test_hydra_rerun_from_a_pickle_is_refused(esk, tmp_path: Path) -> None:
    """Hydra's --experimental-rerun unpickles config.pickle: code from a file. esk refuses it."""
    (tmp_path / "config.pickle").write_bytes(b"not read")
    code, _, err = esk("run", "--experimental-rerun", str(tmp_path / "config.pickle"))
    assert code == 2
    assert (
        err == "esk: --experimental-rerun is not supported: it unpickles a file; rerun with the run's overrides (.hydra/overrides.yaml)\n"
    )


def test_a_file_edited_between_compositions_is_checked_again(esk, config_dir, marker: Path) -> None:
    """Files are parsed once per content (sweeps compose many times in one process): an edit is seen and checked."""
    valid = (Path(__file__).parents[2] / "conf" / "task" / "lift_brick.yaml").read_text()
    root = config_dir("task/mine.yaml", valid)
    code, _, err = esk("check", "--config-dir", str(root), "task=mine")
    assert code == 0, err
    config_dir("task/mine.yaml", "# @package _global_\n" + CALLBACK)
    code, _, err = esk("check", "--config-dir", str(root), "task=mine")
    assert code == 2 and "YAML names registered things" in err, err
    assert not marker.exists()


def test_a_cached_file_is_a_fresh_copy_each_time() -> None:
    """Hydra mutates what a source returns (it pops ``defaults``): each load gets its own copy."""
    from hydra import compose, initialize_config_module

    from engine.app import config_guard

    config_guard.install()
    with initialize_config_module("conf", version_base=None):
        a = compose("config", overrides=["task=lift_brick", "seed=1"])
        b = compose("config", overrides=["task=lift_brick", "seed=2"])
    assert a.seed == 1 and b.seed == 2 and a.loop == b.loop and a.task.name == "lift_brick"
    assert config_guard._loaded, "the second composition read the files from the cache"


def test_a_cached_composition_is_a_fresh_copy_and_an_edit_composes_again(config_dir) -> None:
    """Whole compositions are cached per process (a sweep composes each point twice): each one is a fresh copy,
    and a config file edited between two identical compositions is composed (and checked) again."""
    from hydra import compose, initialize_config_module

    from engine.app import config_guard

    config_guard.install()
    valid = (Path(__file__).parents[2] / "conf" / "task" / "lift_brick.yaml").read_text()
    root = config_dir("task/mine.yaml", valid)
    overrides = ["task=mine", f"hydra.searchpath=[file://{root}]"]
    with initialize_config_module("conf", version_base=None):
        first = compose("config", overrides=overrides)
        first.task.instruction = "mutated by a caller"
        again = compose("config", overrides=overrides)
        assert again.task.instruction == "lift the brick"
        keys = [key for key in config_guard._composed if key[1] == tuple(overrides)]
        assert len(keys) == 1, "both compositions share one cache entry"
        fingerprint, env, data = config_guard._composed[keys[0]]
        cached = pickle.loads(data)
        cached.task.instruction = "from the cache"  # what the next identical composition copies
        config_guard._composed[keys[0]] = (fingerprint, env, pickle.dumps(cached))
        assert compose("config", overrides=overrides).task.instruction == "from the cache"
        config_dir("task/mine.yaml", valid.replace("lift the brick", "lift the brick, then hold it"))
        assert compose("config", overrides=overrides).task.instruction == "lift the brick, then hold it"
        config_dir("task/mine.yaml", "# @package _global_\n" + CALLBACK)
        with pytest.raises(Exception, match="YAML names registered things"):
            compose("config", overrides=overrides)
