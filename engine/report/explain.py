"""Why an episode failed, in one line: the subgoal it was on, the failure code, the evidence in words.

:class:`FailureExplainer` is an observer the runner adds to every episode; its :meth:`~FailureExplainer.explain`
goes into the episode's ``summary.json`` row as ``failure`` (``subgoal``, ``code``, ``source``, ``evidence``,
``words``), which the console line of ``esk run`` and the report's failing-seed tables show.
"""

from __future__ import annotations

from typing import Any

from engine.runtime.events import ArtifactWritten, ChunkExecuted, EpisodeStart, Event, FailureRecorded

#: Codes that only say a budget ran out: the failure before them is the cause.
CONSEQUENCES = ("budget_exhausted",)


def _metres(value: Any) -> str:
    return f"{float(value):.3f} m" if isinstance(value, int | float) else str(value)


def in_words(code: str, evidence: dict[str, Any]) -> str:
    """The evidence of a failure as a phrase a person reads."""
    e = evidence or {}
    if code == "unreachable":
        return f"the target {e.get('target')} is out of the arm's reach (inverse kinematics misses it by {_metres(e.get('residual'))}; the hand is {_metres(e.get('distance'))} away)"
    if code == "no_progress" and "trend" in e:
        trend = " → ".join(f"{d:.3f}" for d in e["trend"])
        return f"the hand stopped getting closer: {_metres(e['distance'])} from the target (best {_metres(e['best'])}), last distances {trend} m"
    if code == "no_progress" and "max_chunks" in e:
        return f"not done after {e['chunks']} chunks (the verifier allows {e['max_chunks']})"
    if code == "object_dropped":
        return f"the object left the hand (held: {e.get('held')}, hand {_metres(e.get('pinch_to_object'))} from it)"
    if code == "grasp_failed":
        return f"the fingers closed (closure {e.get('closure')}) without holding the object"
    if code == "misplaced":
        return "the object was let go away from its target"
    if code == "budget_exhausted":
        return f"the '{e.get('budget')}' budget ran out (route '{e.get('route')}')"
    if code == "time":
        return "the episode's time limit ran out"
    if code == "task_invalid":
        return "the task cannot be done as sampled"
    shown = {k: v for k, v in e.items() if k not in ("traceback", "pinch", "object_pos")}
    return ", ".join(f"{k} {v}" for k, v in list(shown.items())[:6])


class FailureExplainer:
    """Observer keeping the active subgoal and the failures of one episode."""

    def __init__(self) -> None:
        self.subgoal: str | None = None
        self.failures: list[FailureRecorded] = []

    def on_event(self, ev: Event) -> None:
        """Track the subgoal and every failure."""
        if isinstance(ev, EpisodeStart):
            self.subgoal, self.failures = None, []
        elif isinstance(ev, ChunkExecuted) and ev.subgoal:
            self.subgoal = ev.subgoal
        elif isinstance(ev, ArtifactWritten) and ev.kind == "subgoal" and isinstance(ev.summary, dict):
            self.subgoal = ev.summary.get("text") or self.subgoal
        elif isinstance(ev, FailureRecorded):
            self.failures.append(ev)

    def explain(self, success: bool, reason: str) -> dict[str, Any] | None:
        """The cause of a failed episode (None for a success)."""
        if success:
            return None
        causes = [f for f in self.failures if f.code not in CONSEQUENCES] or self.failures
        if causes:
            f = causes[-1]
            code, source, evidence = f.code, f.source, dict(f.evidence)
        else:
            code, source, evidence = ("verification_error" if reason == "finish" else reason), "env", {}
        evidence = {k: v for k, v in evidence.items() if k != "traceback"}
        words = (
            in_words(code, evidence)
            if code != "verification_error"
            else "the verifier said finish but the task's evaluator says the task is not done"
        )
        return {"subgoal": self.subgoal, "code": code, "source": source, "reason": reason, "evidence": evidence, "words": words}


def one_line(failure: dict[str, Any]) -> str:
    """``on 'approach box': no_progress — the hand stopped …``."""
    where = f"on '{failure['subgoal']}'" if failure.get("subgoal") else "before any subgoal"
    return f"{where}: {failure['code']} — {failure['words']}"
