"""All four components learned or templated on lift_brick: learned actor, learned verifier, learned scheduler, template planner.

    nice -n 10 .venv/bin/python benchmarks/agentic_all_learned.py --actor outputs/agentic/actor/train/checkpoint \
        --models outputs/agentic/models/dm_control --tasks lift_brick --episodes 20

Rows: the learned actor with the oracle verifier and the rule scheduler, then with the learned verifier, then with
the learned scheduler (masked) as well; the expert actor with everything else learned for reference. Seeds 100000+,
no injected faults. The actor is the `learn` branch's features actor (`esk collect` → `esk dataset build` →
`esk train learner=actor`); verifier and scheduler are the models `agentic_components.py` trained (expert traces).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agentic_common import RESULTS, closed_loop, write_json


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--actor", required=True)
    ap.add_argument("--models", required=True)
    ap.add_argument("--tasks", nargs="+", default=["lift_brick"])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--out", default=str(RESULTS / "agentic_all_learned.json"))
    ap.add_argument("--override", nargs="*", default=[], help="config overrides for every row (the loop the actor was calibrated with)")
    ap.add_argument(
        "--oracle-override", nargs="*", default=[], help="overrides for the rows with the oracle verifier only (its tolerances)"
    )
    ap.add_argument("--rows", nargs="+", default=["oracle", "verifier", "all", "expert"], choices=["oracle", "verifier", "all", "expert"])
    a = ap.parse_args()
    m = Path(a.models)
    actor = ["actor=learned", f"actor.checkpoint={a.actor}"]
    ver = ["verifier=learned", f"verifier.checkpoint={m / 'verifier' / 'checkpoint'}"]
    sch = ["scheduler=learned", f"scheduler.checkpoint={m / 'scheduler' / 'checkpoint'}"]
    seeds = list(range(100000, 100000 + a.episodes))
    out: dict = {
        "actor": a.actor,
        "models": a.models,
        "seeds": [seeds[0], seeds[-1]],
        "override": a.override,
        "oracle_override": a.oracle_override,
    }
    for task in a.tasks:
        rows = {
            "oracle": ("learned actor, oracle verifier, rule scheduler", [*actor, *a.oracle_override]),
            "verifier": ("learned actor + learned verifier", [*actor, *ver]),
            "all": ("learned actor + learned verifier + learned scheduler (all learned, template planner)", [*actor, *ver, *sch]),
            "expert": ("expert actor + learned verifier + learned scheduler", [*ver, *sch]),
        }
        out[task] = out.get(task, {})
        for key in a.rows:
            name, overrides = rows[key]
            out[task][name] = closed_loop([f"task={task}", *overrides, *a.override], seeds)
            print(task, name, out[task][name], flush=True)
            write_json(Path(a.out), out)


if __name__ == "__main__":
    main()
