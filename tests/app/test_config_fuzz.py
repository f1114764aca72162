"""Random mutations of the shipped YAML never give a traceback, an exit code other than 0 or 2, or a stray write.

Exit 2 prints one ``esk: …`` line per problem.

Each case takes a shipped config file, applies one to three mutations (lines deleted, duplicated, swapped or
re-indented; values replaced by hostile tokens; hostile lines inserted: package headers, callbacks,
``_target_``, aliases, interpolations; raw bytes), installs it as ``<group>/fuzz.yaml`` of a user config dir
and runs ``esk check`` (and, for the toy world, ``esk run``) in an empty working dir. Afterwards nothing may
exist outside the run dir that was not there before. Scale up with ``ESK_FUZZ_EXAMPLES=2000``; the outcome
counts are printed (``pytest -s``).
"""

from __future__ import annotations

import os
import tempfile
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

ROOT = Path(__file__).resolve().parents[2]
CONF = ROOT / "conf"
SOURCES = sorted(
    p.relative_to(CONF).as_posix() for p in CONF.rglob("*.yaml") if not p.relative_to(CONF).as_posix().startswith(("hydra/", "config.yaml"))
)
TOY_SOURCES = [
    "task/toy_pick.yaml",
    "task/toy_sort.yaml",
    "loop/default.yaml",
    "loop/compact.yaml",
    "actor/expert.yaml",
    "scheduler/rule.yaml",
    "env/toy.yaml",
]
TOKENS = [
    "nan",
    ".inf",
    "-.inf",
    "-1",
    "0",
    "1e9",
    "null",
    "[]",
    "{}",
    "''",
    "*a",
    "&a 3",
    "${oc.env:HOME}",
    "${nope}",
    "???",
    "true",
    "[1, 2",
    '"open',
    "!!python/object:os.system",
    "<script>x</script>",
    "é",
    "{a: {b: {c: d}}}",
]
LINES = [
    "# @package _global_",
    "# @package hydra",
    "hydra:\n  callbacks:\n    x:\n      _target_: os.getcwd",
    "hydra:\n  searchpath: [pkg://os]",
    "_target_: os.system",
    "defaults:\n  - override /hydra/job_logging: none",
    "defaults:\n  - /experiment: toy",
    "bogus: 1",
    "  nested: [1, 2]",
    "name: dup",
    "x: &x [1, 2]\ny: [*x, *x, *x]",
    "- item",
    "\t",
    "run:\n  episodes: 1e9",
]
EXAMPLES = int(os.environ.get("ESK_FUZZ_EXAMPLES", "30"))


@st.composite
def mutated(draw: st.DrawFn, sources: list[str]) -> tuple[str, bytes]:
    """(shipped file, its mutated bytes)."""
    source = draw(st.sampled_from(sources))
    lines = (CONF / source).read_text(encoding="utf-8").splitlines()
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["delete", "duplicate", "swap", "indent", "value", "insert", "bytes"]))
        i = draw(st.integers(0, max(len(lines) - 1, 0)))
        j = draw(st.integers(0, max(len(lines) - 1, 0)))
        if not lines:
            lines = [""]
        if op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "swap":
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "indent":
            lines[i] = ("  " + lines[i]) if draw(st.booleans()) else lines[i][2:]
        elif op == "value" and ":" in lines[i]:
            key = lines[i].split(":", 1)[0]
            lines[i] = f"{key}: {draw(st.sampled_from(TOKENS))}"
        elif op == "insert":
            lines.insert(i, draw(st.sampled_from(LINES)))
    data = ("\n".join(lines) + "\n").encode("utf-8")
    if draw(st.integers(0, 9)) == 0:  # now and then raw bytes (not UTF-8, control characters)
        at = draw(st.integers(0, len(data)))
        data = data[:at] + draw(st.binary(min_size=1, max_size=4)) + data[at:]
    return source, data


def select(source: str) -> str:
    group = source.rsplit("/", 1)[0]
    return f"+{group}=fuzz" if group == "experiment" else f"{group}=fuzz"


def files_under(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def check_case(esk, verb: str, source: str, data: bytes, outcomes: Counter[int]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp)
        conf, work = tmp_path / "conf", tmp_path / "work"
        (conf / source).parent.mkdir(parents=True)
        (conf / source).with_name("fuzz.yaml").write_bytes(data)
        work.mkdir()
        before = files_under(tmp_path)
        extra = ["+experiment=toy", "run.episodes=1", "run.progress=false", f"hydra.run.dir={work / 'run'}"] if verb == "run" else []
        if verb == "run" and source.startswith("task/"):
            extra.insert(1, "env=toy")
        cwd = os.getcwd()
        os.chdir(work)
        try:
            code, out, err = esk(verb, "--config-dir", str(conf), select(source), *extra)
        finally:
            os.chdir(cwd)
        outcomes[code] += 1
        case = f"{verb} {source} -> exit {code}: {err[-400:]!r}\n--- file:\n{data[:2000]!r}"
        assert code in (0, 2), case
        assert "Traceback" not in err + out and "internal error" not in err, case
        if code == 2:  # one line per problem, each naming its key or file
            assert err.endswith("\n") and all(line.startswith("esk: ") for line in err.splitlines()), case
        stray = {p for p in files_under(tmp_path) - before if not p.startswith("work/run")}
        assert stray == set(), f"{case}\nwrote outside the run dir: {sorted(stray)}"


@pytest.mark.parametrize(("verb", "sources", "n"), [("check", SOURCES, EXAMPLES), ("run", TOY_SOURCES, max(EXAMPLES // 4, 10))])
def test_config_mutations_exit_0_or_2_and_write_nothing_outside_the_run_dir(esk, verb: str, sources: list[str], n: int) -> None:
    outcomes: Counter[int] = Counter()

    @settings(max_examples=n, deadline=None, database=None, suppress_health_check=list(HealthCheck))
    @given(case=mutated(sources))
    def one(case: tuple[str, bytes]) -> None:
        check_case(esk, verb, *case, outcomes)

    one()
    print(f"\nconfig fuzz ({verb}): {sum(outcomes.values())} cases, by exit code: {dict(sorted(outcomes.items()))}")
    assert set(outcomes) <= {0, 2}
