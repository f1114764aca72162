"""What ``esk run`` shows while it works: a rich progress bar and a live line per episode (an observer)."""

from __future__ import annotations

from typing import Any, Self

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from engine.runtime.events import ArtifactWritten, ChunkExecuted, EpisodeStart, Event, PhaseChanged


class RunProgress:
    """Episode bar plus ``phase | subgoal | chunk | verdict`` of the running episode."""

    def __init__(self, total: int, console: Console, live: bool) -> None:
        self.console = console
        self.live = live
        self.total = total
        self.successes = 0
        self.finished = 0
        self.progress = Progress(
            TextColumn("[bold]episodes"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[status]}"),
            TimeElapsedColumn(),
            console=console,
            disable=not live,
            transient=False,
        )
        self.task = self.progress.add_task("run", total=total, status="")
        self._status: dict[str, str] = {}

    def __enter__(self) -> Self:
        self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()

    def on_event(self, ev: Event) -> None:
        """Update the live line (only when live: cheap otherwise)."""
        if not self.live:
            return
        s = self._status
        if isinstance(ev, EpisodeStart):
            s.clear()
            s["seed"] = f"seed {ev.seed}"
        elif isinstance(ev, PhaseChanged):
            s["phase"] = ev.dest
        elif isinstance(ev, ChunkExecuted):
            s["chunk"] = f"chunk@{ev.env_steps}"
        elif isinstance(ev, ArtifactWritten) and ev.kind in ("subgoal", "verification"):
            summary = ev.summary if isinstance(ev.summary, dict) else {}
            s[ev.kind] = summary.get("text", "") if ev.kind == "subgoal" else f"→ {summary.get('route', '')}"
        else:
            return
        order = ("seed", "phase", "subgoal", "chunk", "verification")
        self.progress.update(self.task, status=" | ".join(s[k] for k in order if s.get(k)))

    def episode_done(self, row: dict[str, Any], resumed: bool) -> None:
        """Advance the bar and print one plain line (kept in CI logs)."""
        self.finished += 1
        self.successes += bool(row["success"])
        verdict = "[green]success[/]" if row["success"] else "[red]failure[/]"
        note = " (from a previous run)" if resumed else ""
        self.console.print(
            f"episode {row['episode']} seed {row['seed']}: {verdict} ({row['reason']}) in {row['env_steps']} env steps, "
            f"{row['chunks']} chunks, {row['recoveries']} recoveries, {row['blocked']} blocked, {row['infra_failures']} infra, {row['wall_s']:.2f}s{note}"
        )
        if row.get("failure"):
            from engine.report.explain import one_line

            self.console.print(f"  failed {one_line(row['failure'])}", markup=False, highlight=False)
        self.progress.update(self.task, advance=1, status=f"{self.successes}/{self.finished} succeeded")


def summary_table(summary: dict[str, Any]) -> Table:
    """The end-of-run table."""
    table = Table(title=f"{summary['task']} — success {summary['successes']}/{len(summary['episodes'])} ({summary['success_rate']:.0%})")
    for col in ("episode", "seed", "success", "reason", "env steps", "decisions", "chunks", "recoveries", "blocked", "infra", "wall s"):
        table.add_column(col, justify="right" if col not in ("reason", "success") else "left")
    for e in summary["episodes"]:
        table.add_row(
            str(e["episode"]),
            str(e["seed"]),
            "yes" if e["success"] else "no",
            e["reason"],
            str(e["env_steps"]),
            str(e["decisions"]),
            str(e["chunks"]),
            str(e["recoveries"]),
            str(e["blocked"]),
            str(e["infra_failures"]),
            f"{e['wall_s']:.2f}",
        )
    return table
