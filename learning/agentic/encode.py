"""Numbers from a verifier's request and from the scheduler's Ψ (numpy only: training and deployment run this code).

**Verifier** (:class:`VerifierEncoder`): the robot's readings (the observation keys that name no plan entity, in a
fixed order), the hand position, and for the subgoal's object and target (its arguments) their position, position
relative to the hand, distances, the region's half extents and whether the object lies inside the target region;
the object's offset to the target; chunks spent, the subgoal's index and whether it is the plan's last; the verb.
Only the request's fields: no privileged state.

**Scheduler** (:class:`PsiEncoder`): a structured encoding of Ψ (the dict :meth:`ContextBuilder.build` returns):
the phase, every artifact's existence and freshness, the admissible set, the latest verification route and failure,
the last ``HISTORY`` decisions with their outcomes, the latest error, the budgets' used fractions, plan progress.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from engine import Subgoal
from learning.features import roles


def fixed_readings(obs: Mapping[str, Any], keys: Sequence[tuple[str, int]], trained_on: str) -> list[np.ndarray]:
    """The readings of ``keys`` ((key, length) pairs), each cut or zero-padded to its length; a missing key is a
    KeyError naming it and ``trained_on``."""
    parts = []
    for k, n in keys:
        if k not in obs:
            raise KeyError(f"the observation lacks {k!r} ({trained_on})")
        a = np.asarray(obs[k], dtype=np.float64).reshape(-1)
        parts.append(a[:n] if len(a) >= n else np.concatenate([a, np.zeros(n - len(a))]))
    return parts


#: Keys that give the hand's (or gripper's) position, first found wins.
HAND_KEYS = ("jaco_arm/jaco_hand/pinch_site_pos", "gripper/position")
#: Past decisions Ψ's encoding keeps.
HISTORY = 3
#: Outcome classes of a history entry.
OUTCOMES = ("ok", "blocked", "failed")
#: Error kinds of Ψ's error list.
ERROR_KINDS = ("blocked", "failure", "infra")


def _pad3(v: Any) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).reshape(-1)[:3]
    return np.concatenate([a, np.zeros(3 - len(a))])


def _numeric(v: Any) -> bool:
    a = np.asarray(v)
    return a.dtype.kind in "fiub" and not (a.dtype == np.uint8 and a.ndim == 3)


def entity_names(plans: Sequence[Sequence[str]]) -> set[str]:
    """Every argument named in the plans' subgoals (objects, regions)."""
    return {a for plan in plans for t in plan for a in Subgoal.parse(t).args}


class VerifierEncoder:
    """``(observation, subgoal, plan, index, chunks) → features`` with a key layout fixed at training time."""

    def __init__(self, robot_keys: Sequence[tuple[str, int]], verbs: Sequence[str]) -> None:
        self.robot_keys = [(str(k), int(n)) for k, n in robot_keys]
        self.verbs = list(verbs)

    @classmethod
    def fit(cls, observations: Sequence[Mapping[str, Any]], plans: Sequence[Sequence[str]]) -> VerifierEncoder:
        """The robot keys (numeric, naming no plan entity, present in every observation) and the verbs seen."""
        names = entity_names(plans)
        common = set(observations[0]) if observations else set()
        for o in observations:
            common &= set(o)
        keys = sorted(k for k in common if k.split("/")[0] not in names and _numeric(observations[0][k]))
        verbs = sorted({Subgoal.parse(t).verb for p in plans for t in p})
        return cls([(k, int(np.asarray(observations[0][k]).size)) for k in keys], verbs)

    @property
    def dim(self) -> int:
        """Length of a feature row."""
        return sum(n for _, n in self.robot_keys) + 3 + 2 * 13 + 5 + 3 + len(self.verbs) + 1

    def config(self) -> dict[str, Any]:
        """What a checkpoint stores to rebuild this encoder."""
        return {"robot_keys": self.robot_keys, "verbs": self.verbs}

    def __call__(self, obs: Mapping[str, Any], subgoal: str, plan: Sequence[str], index: int, chunks: int) -> np.ndarray:
        """One feature row (float32)."""
        parts = fixed_readings(obs, self.robot_keys, "the verifier was trained on another robot or env")
        hand = next((_pad3(obs[k]) for k in HAND_KEYS if k in obs), np.zeros(3))
        sg = Subgoal.parse(subgoal)
        obj, target = roles(subgoal, plan, index)  # an argument-less subgoal (retreat) acts on the object the plan last named
        slots, pos, half, present = [], [], [], []
        for name in (obj, target):
            p, h, here, region = np.zeros(3), np.zeros(3), 0.0, 0.0
            if name is not None and f"{name}/position" in obs:
                p, here = _pad3(obs[f"{name}/position"]), 1.0
            elif name is not None and f"{name}/center" in obs:
                p, h, here, region = _pad3(obs[f"{name}/center"]), _pad3(obs.get(f"{name}/half", np.zeros(3))), 1.0, 1.0
            rel = (p - hand) * here
            slots.append(np.concatenate([p, rel, h, [np.linalg.norm(rel[:2]), np.linalg.norm(rel), here, region]]))
            pos.append(p)
            half.append(h)
            present.append(here)
        diff = (pos[1] - pos[0]) * (present[0] * present[1])
        inside = float(present[0] * present[1] * bool(np.all(np.abs(diff[:2]) <= half[1][:2]))) if half[1].any() else 0.0
        last = 1.0 if index >= len(plan) - 1 else 0.0
        tail = np.array([np.linalg.norm(diff[:2]), inside, chunks / 10.0, index / 10.0, last])
        verb = np.zeros(len(self.verbs) + 1)
        verb[self.verbs.index(sg.verb) + 1 if sg.verb in self.verbs else 0] = 1.0
        return np.concatenate([*parts, hand, slots[0], slots[1], tail, diff, verb]).astype(np.float32)


class PsiEncoder:
    """Ψ (a dict) → a fixed-length vector; labels are the loop's decisions (``run:<skill>``, ``advance``, ``finish``)."""

    def __init__(
        self,
        labels: Sequence[str],
        phases: Sequence[str],
        kinds: Sequence[str],
        routes: Sequence[str],
        budgets: Sequence[str],
        codes: Sequence[str],
    ) -> None:
        self.labels, self.phases, self.kinds = list(labels), list(phases), list(kinds)
        self.routes, self.budgets, self.codes = list(routes), list(budgets), list(codes)
        self._label = {x: i for i, x in enumerate(self.labels)}

    @classmethod
    def of_loop(cls, compiled: Any, codes: Sequence[str] = ()) -> PsiEncoder:
        """The layout of a compiled loop (its skills, phases, artifact kinds, routes and budgets)."""
        labels = [f"run:{s}" for s in sorted(compiled.skills)] + ["advance", "finish"]
        return cls(
            labels,
            list(compiled.order),
            sorted(compiled.spec.artifacts),
            sorted(compiled.routes),
            sorted(compiled.budgets),
            sorted(set(codes)),
        )

    def config(self) -> dict[str, Any]:
        """What a checkpoint stores to rebuild this encoder."""
        return {
            "labels": self.labels,
            "phases": self.phases,
            "kinds": self.kinds,
            "routes": self.routes,
            "budgets": self.budgets,
            "codes": self.codes,
        }

    @property
    def dim(self) -> int:
        """Length of a feature row."""
        L, R, C = len(self.labels), len(self.routes) + 1, len(self.codes) + 1
        return (
            len(self.phases)
            + 2 * len(self.kinds)
            + L
            + R
            + C
            + HISTORY * (L + 1 + len(OUTCOMES))
            + len(ERROR_KINDS)
            + 1
            + C
            + len(self.budgets)
            + 4
        )

    def label_index(self, label: str) -> int:
        """Index of a decision label (``-1`` when the loop has no such decision)."""
        return self._label.get(label, -1)

    def mask(self, admissible: Sequence[str]) -> np.ndarray:
        """Boolean (L,): which labels the admissible set holds."""
        m = np.zeros(len(self.labels), dtype=bool)
        for a in admissible:
            i = self._label.get(a, -1)
            if i >= 0:
                m[i] = True
        return m

    def _onehot(self, vocab: Sequence[str], value: Any, none: bool = True) -> np.ndarray:
        out = np.zeros(len(vocab) + (1 if none else 0))
        if value in vocab:
            out[list(vocab).index(value) + (1 if none else 0)] = 1.0
        elif none:
            out[0] = 1.0
        return out

    def __call__(self, ctx: Mapping[str, Any]) -> np.ndarray:
        """One feature row (float32) for Ψ."""
        parts = [self._onehot(self.phases, ctx.get("phase"), none=False)]
        arts = ctx.get("artifacts", {}) or {}
        flags = np.zeros(2 * len(self.kinds))
        for i, k in enumerate(self.kinds):
            if k in arts:
                flags[2 * i] = 1.0
                flags[2 * i + 1] = 1.0 if arts[k].get("fresh") else 0.0
        parts.append(flags)
        parts.append(self.mask(ctx.get("admissible", [])).astype(np.float64))
        ver = (arts.get("verification") or {}).get("summary") or {}
        fresh_ver = bool((arts.get("verification") or {}).get("fresh"))
        parts.append(self._onehot(self.routes, ver.get("route") if fresh_ver else None))
        parts.append(self._onehot(self.codes, ver.get("failure") if fresh_ver else None))
        hist = list(ctx.get("history", []))[-HISTORY:]
        hist = [None] * (HISTORY - len(hist)) + hist
        for h in hist:
            dec = np.zeros(len(self.labels) + 1)
            out = np.zeros(len(OUTCOMES))
            if h is not None:
                i = self._label.get(str(h.get("decision")), -1)
                dec[i + 1 if i >= 0 else 0] = 1.0
                o = str(h.get("outcome", "ok")).split(":")[0]
                if o in OUTCOMES:
                    out[OUTCOMES.index(o)] = 1.0
            parts += [dec, out]
        errors = list(ctx.get("errors", []))
        last = errors[-1] if errors else None
        err = np.zeros(len(ERROR_KINDS) + 1)
        err[ERROR_KINDS.index(last["kind"]) + 1 if last is not None and last.get("kind") in ERROR_KINDS else 0] = 1.0
        parts += [err, self._onehot(self.codes, last.get("code") if last else None)]
        budgets = ctx.get("budgets", {}) or {}
        parts.append(np.array([min(2.0, budgets[b]["used"] / max(1, budgets[b]["limit"])) if b in budgets else 0.0 for b in self.budgets]))
        plan = list(ctx.get("plan", []))
        n = max(1, len(plan))
        done = sum(p.get("status") == "done" for p in plan)
        sub = ctx.get("subgoal") or {}
        index = sub.get("index", -1) if isinstance(sub, dict) else -1
        parts.append(
            np.array([done / n, (index + 1) / n, float(bool(plan)), float(any(p.get("status") in ("pending", "active") for p in plan))])
        )
        return np.concatenate(parts).astype(np.float32)


#: Used-fraction bins of a budget in Ψ's token form (0, <¼, <½, <¾, <1, spent).
BUDGET_BINS = 6


class PsiTokens(PsiEncoder):
    """Ψ as a token sequence, for the sequence-model scheduler (``learner.model=gru``): the last ``history``
    decisions with their outcomes (oldest first), then the state — the phase, every artifact with its freshness,
    the admissible set, the latest verification (route, failure), the latest error (kind, code), each budget's used
    fraction (binned) and plan progress (binned). Ids are padded with 0 at the end, cut from the front."""

    def __init__(self, *layout: Sequence[str], length: int = 96, history: int = 12, **named: Sequence[str]) -> None:
        """``layout``: :class:`PsiEncoder`'s (labels, phases, kinds, routes, budgets, codes)."""
        super().__init__(*layout, **named)
        self.length, self.history = int(length), int(history)
        vocab = ["<pad>", "<unk>", "<state>"]
        vocab += [f"hist:{x}" for x in self.labels] + [f"out:{o}" for o in OUTCOMES]
        vocab += [f"phase:{p}" for p in self.phases]
        vocab += [f"art:{k}:{f}" for k in self.kinds for f in ("fresh", "stale")]
        vocab += [f"adm:{x}" for x in self.labels]
        vocab += [f"ver:{r}" for r in self.routes] + [f"verfail:{c}" for c in self.codes]
        vocab += [f"err:{k}" for k in ERROR_KINDS] + [f"code:{c}" for c in self.codes]
        vocab += [f"budget:{b}:{i}" for b in self.budgets for i in range(BUDGET_BINS)]
        vocab += [f"done:{i}" for i in range(BUDGET_BINS)] + [f"at:{i}" for i in range(BUDGET_BINS)] + ["plan:none", "plan:left"]
        self.vocab = vocab
        self._tok = {t: i for i, t in enumerate(vocab)}

    @classmethod
    def of_loop(cls, compiled: Any, codes: Sequence[str] = (), length: int = 96, history: int = 12) -> PsiTokens:
        """The token layout of a compiled loop."""
        base = PsiEncoder.of_loop(compiled, codes).config()
        return cls(**base, length=length, history=history)

    def config(self) -> dict[str, Any]:
        """What a checkpoint stores to rebuild this encoder (``sequence`` marks the token form)."""
        return {**super().config(), "length": self.length, "history": self.history, "sequence": True}

    @property
    def dim(self) -> int:
        """Length of a token row."""
        return self.length

    @staticmethod
    def _bin(frac: float) -> int:
        return 0 if frac <= 0 else BUDGET_BINS - 1 if frac >= 1 else 1 + min(BUDGET_BINS - 3, int(frac * (BUDGET_BINS - 2)))

    def tokens(self, ctx: Mapping[str, Any]) -> list[str]:
        """Ψ's tokens as strings (unknown names are kept and map to ``<unk>``)."""
        out: list[str] = []
        for h in list(ctx.get("history", []))[-self.history :]:
            out += [f"hist:{h.get('decision')}", f"out:{str(h.get('outcome', 'ok')).split(':')[0]}"]
        out += ["<state>", f"phase:{ctx.get('phase')}"]
        arts = ctx.get("artifacts", {}) or {}
        out += [f"art:{k}:{'fresh' if arts[k].get('fresh') else 'stale'}" for k in self.kinds if k in arts]
        out += [f"adm:{a}" for a in ctx.get("admissible", [])]
        ver = arts.get("verification") or {}
        if ver.get("fresh"):
            summary = ver.get("summary") or {}
            out.append(f"ver:{summary.get('route')}")
            if summary.get("failure"):
                out.append(f"verfail:{summary.get('failure')}")
        errors = list(ctx.get("errors", []))
        if errors:
            out += [f"err:{errors[-1].get('kind')}", f"code:{errors[-1].get('code')}"]
        budgets = ctx.get("budgets", {}) or {}
        out += [f"budget:{b}:{self._bin(budgets[b]['used'] / max(1, budgets[b]['limit']))}" for b in self.budgets if b in budgets]
        plan = list(ctx.get("plan", []))
        if not plan:
            return [*out, "plan:none"]
        n = len(plan)
        sub = ctx.get("subgoal") or {}
        index = sub.get("index", -1) if isinstance(sub, dict) else -1
        out += [f"done:{self._bin(sum(p.get('status') == 'done' for p in plan) / n)}", f"at:{self._bin((index + 1) / n)}"]
        if any(p.get("status") in ("pending", "active") for p in plan):
            out.append("plan:left")
        return out

    def __call__(self, ctx: Mapping[str, Any]) -> np.ndarray:  # type: ignore[override]
        """One row of token ids (int64, length :attr:`length`)."""
        ids = [self._tok.get(t, 1) for t in self.tokens(ctx)][-self.length :]
        row = np.zeros(self.length, dtype=np.int64)
        row[: len(ids)] = ids
        return row


def psi_encoder(config: Mapping[str, Any]) -> PsiEncoder:
    """The Ψ encoder a checkpoint's ``encoder`` config describes (features, or tokens when ``sequence`` is set)."""
    c = dict(config)
    if c.pop("sequence", False):
        return PsiTokens(**c)
    return PsiEncoder(**c)
