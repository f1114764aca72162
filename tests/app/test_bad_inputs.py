"""Every bad input: exit 2, one line naming the key path or the file, no traceback (literal messages)."""

from __future__ import annotations

from pathlib import Path

import pytest

TASK = "name: mine\ninstruction: lift the brick\nbuiltin: lift_brick\nplan: [approach brick, descend brick, grasp brick, lift brick]\n"
LAUGHS = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + "".join(
    f"{b}: &{b} [{', '.join([f'*{a}'] * 9)}]\n" for a, b in zip("abcdefgh", "bcdefghi", strict=True)
)


def one_line(err: str) -> str:
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err.rstrip("\n")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name: [mine\nbuiltin: lift_brick\n", "{f}:2:8: YAML syntax error: expected ',' or ']', but got ':'"),
        ("name: mine\nbuiltin: lift_brick\nname: again\n", "{f}:3: duplicate key 'name'; keep one of them"),
        (b"name: caf\xe9\nbuiltin: lift_brick\n", "{f}: not UTF-8 text (byte 0xe9 at offset 9); save the file as UTF-8"),
        (LAUGHS, "{f}: YAML expands to more than 20,000 nodes (aliases of aliases?); write the values out instead of nesting aliases"),
        ("k: " + "x" * 300_000 + "\n", "{f}: config file too large (over 256 KiB); split it, or keep data out of config files"),
    ],
    ids=["syntax", "duplicate_key", "not_utf8", "billion_laughs", "oversized"],
)
def test_bad_config_files_name_the_file(esk, config_dir, text: str | bytes, message: str) -> None:
    root = config_dir("task/mine.yaml", text)
    code, _, err = esk("check", "--config-dir", str(root), "task=mine")
    assert code == 2
    assert one_line(err) == "esk: config error: " + message.format(f=root / "task" / "mine.yaml")


def test_a_fixed_file_passes(esk, config_dir) -> None:
    """Following the advice (one key, valid YAML) makes the error go away."""
    root = config_dir("task/mine.yaml", TASK)
    assert esk("check", "--config-dir", str(root), "task=mine")[0] == 0


OVERRIDES = {
    ("run.episodes=1e9",): "run.episodes: Input should be less than or equal to 1000000 (got 1000000000.0)",
    ("+loop.budgets.extra=nan",): "loop.budgets.extra: must be a finite number (got nan); write a number",
    ("seed=0", "+experiment.weight=inf"): "experiment.weight: must be a finite number (got inf); write a number",
    ("~env.name", "+env.nmae=dm_control"): "env.name: required key is missing; 'nmae' looks like a typo of it; rename 'nmae' to 'name'",
    (
        "~loop.skills.recover.fn",
        "+loop.skills.recover.fun=recover",
    ): "loop.skills.recover.fn: required key is missing; 'fun' looks like a typo of it; rename 'fun' to 'fn'",
    ("graph.overlay=/no/such/run",): "graph.overlay: no such run or sweep dir '/no/such/run'; give a dir that `esk run` wrote",
    ("env.cameras=[front_close,side]",): (
        "env.cameras[1]: Input should be 'front_close', 'front_far', 'top_down', 'left_close' or 'right_close' (got 'side')"
    ),
}


@pytest.mark.parametrize("args", sorted(OVERRIDES))
def test_bad_values_name_the_key(esk, args: tuple[str, ...]) -> None:
    verb = "graph" if any(a.startswith("graph.") for a in args) else "check"
    code, _, err = esk(verb, *args)
    assert code == 2
    assert one_line(err) == "esk: config error: " + OVERRIDES[args]


def test_missing_config_dir(esk) -> None:
    code, _, err = esk("check", "--config-dir", "/no/such/conf")
    assert code == 2
    assert (
        one_line(err)
        == "esk: config error: --config-dir: no such directory '/no/such/conf'; give an existing config dir (it holds group folders such as task/)"
    )


def test_report_of_an_empty_dir(esk, tmp_path: Path) -> None:
    code, _, err = esk("report", str(tmp_path))
    assert code == 2
    assert one_line(err) == f"esk: config error: report.dir: '{tmp_path}' holds no summary.json; give the run or sweep dir of `esk run`"


@pytest.mark.parametrize(
    ("content", "why"),
    [
        ('{"task": ', "not a readable summary (JSONDecodeError: Expecting value: line 1 column 10 (char 9))"),
        ('{"task": "t"}', "not a summary of `esk run` (no list of episode rows)"),
    ],
    ids=["torn", "no_rows"],
)
def test_report_of_a_malformed_summary_names_the_file(esk, tmp_path: Path, content: str, why: str) -> None:
    (tmp_path / "summary.json").write_text(content)
    code, _, err = esk("report", str(tmp_path))
    assert code == 2
    assert (
        one_line(err)
        == f"esk: config error: {tmp_path / 'summary.json'}: {why}; rerun `esk run` into that dir to rewrite it, or remove the file"
    )


@pytest.mark.parametrize(
    ("content", "why"),
    [
        (b"\xff\xfe", "not a trace (not UTF-8 text at byte 0)"),
        (b'{"type": "skill"}\n', "no trace header on the first line"),
        (b"not json\n{}\n", "1: not a JSON line"),
    ],
    ids=["not_utf8", "no_header", "not_json"],
)
def test_report_of_a_malformed_trace_names_the_file(esk, tmp_path: Path, content: bytes, why: str) -> None:
    assert esk("run", "+experiment=toy", f"hydra.run.dir={tmp_path}")[0] == 0
    (tmp_path / "traces" / "episode_0000.jsonl").write_bytes(content)
    code, _, err = esk("report", str(tmp_path), "report.plots=false")
    assert code == 2
    line = one_line(err)
    path = tmp_path / "traces" / "episode_0000.jsonl"
    assert line.startswith(f"esk: bad input: {path}:" if why[0].isdigit() else f"esk: bad input: {path}: {why}"), line
    assert why in line
