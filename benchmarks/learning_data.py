"""Collection and dataset figures: episodes, expert success, frames, wall time per run dir; size on disk per dataset.

    .venv/bin/python benchmarks/learning_data.py --runs RUN_DIR... --datasets DS_DIR... --out benchmarks/results/learning_data.md

Wall time is the sum of the episodes' own wall times (``summary.json``), so it counts the loop and the recording,
not process start-up; it depends on how loaded the machine was (say so next to the figure).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def du(root: Path) -> int:
    """Bytes under ``root``."""
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", nargs="*", default=[])
    p.add_argument("--datasets", nargs="*", default=[])
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--note", default="")
    args = p.parse_args()
    lines = [
        "# Collection and datasets",
        "",
        args.note,
        "",
        "| run | task | episodes | seeds | expert success | frames | wall s (episodes) | s / episode | recordings MiB |",
        "|---|---|---:|---|---:|---:|---:|---:|---:|",
    ]
    for run in map(Path, args.runs):
        s = json.loads((run / "summary.json").read_text())
        eps = s["episodes"]
        frames = sum(e["env_steps"] for e in eps)
        wall = sum(e["wall_s"] for e in eps)
        seeds = f"{min(e['seed'] for e in eps)}–{max(e['seed'] for e in eps)}" if eps else "-"
        lines.append(
            f"| `{run.name}` | {s['task']} | {len(eps)} | {seeds} | {100 * s['success_rate']:.1f}% | {frames} | {wall:.0f} | "
            f"{wall / max(len(eps), 1):.2f} | {du(run / 'recordings') / 2**20:.1f} |"
        )
    lines += [
        "",
        "| dataset | episodes | frames | tasks (subgoal texts) | size MiB | MiB per 1,000 episodes | build s | videos |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for ds in map(Path, args.datasets):
        info = json.loads((ds / "meta" / "info.json").read_text())
        size = du(ds) / 2**20
        videos = [k for k, f in info["features"].items() if f["dtype"] == "video"]
        lines.append(
            f"| `{ds.name}` | {info['total_episodes']} | {info['total_frames']} | {info['total_tasks']} | {size:.1f} | "
            f"{1000 * size / max(info['total_episodes'], 1):.1f} | {info['embodiedskills']['built_s']} | {', '.join(videos) or 'none'} |"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
