"""``scheduler=vlm``, ``planner=vlm``, ``verifier=vlm``: components answered by a VLM over the chat API.

Prompts are rendered from Ψ (:func:`engine.runtime.context.to_prompt`, the text the SFT export writes),
camera images go as data URLs, and every reply must follow a JSON schema generated from the contract
(:mod:`remote.schemas`). A scheduler reply that is not JSON or no decision becomes a :class:`RejectedReply`,
which the guard blocks (``invalid_decision``); one naming an inadmissible skill is passed to the guard,
which blocks it with its own code — a reply is never an action by itself. After ``max_bad_replies``
unusable replies in a row, or when the endpoint is down, slow or broken, the component raises an
:class:`~engine.errors.InfraFailure` with the code, and the episode ends as an infrastructure failure.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from engine import InfraFailure, Observation, Subgoal, Verdict, decision_from_dict
from remote.calls import Recorder
from remote.chat import ChatClient, ChatError, image_url
from remote.mapping import is_image
from remote.params import VLMParams, VLMPlannerParams, VLMVerifierParams
from remote.schemas import DECISION, PLAN, VERDICT, decision_schema, options_text, plan_schema, verdict_schema

SCHEDULER_SYSTEM = (
    "You are the scheduler of a robot's agent loop. Given the compact context, choose the next decision "
    "from the admissible options. Reply with JSON that follows the schema, nothing else."
)
PLANNER_SYSTEM = (
    "You are the planner of a robot. Decompose the task into ordered subgoals, each 'VERB OBJECT [PREP TARGET]' "
    "using the scene's names. Reply with JSON that follows the schema, nothing else."
)
VERIFIER_SYSTEM = (
    "You are the verifier of a robot. Judge from the images whether the active subgoal is done and choose the route: "
    "advance (done, next subgoal), continue (not yet, another chunk), recover (something went wrong), finish (the "
    "last subgoal is done). Reply with JSON that follows the schema, nothing else."
)


@dataclass(frozen=True)
class RejectedReply:
    """A VLM reply that is no decision. The guard blocks it (``invalid_decision``); ``code`` says why."""

    code: str
    detail: str


class Unusable(ValueError):
    """A reply that parsed but cannot be used, by code."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


def _images(observation: Mapping[str, Any] | None, enabled: bool) -> list[dict[str, Any]]:
    if not enabled or not observation:
        return []
    return [image_url(v) for _, v in sorted(observation.items()) if is_image(v)]


def _observation(store: Any) -> Mapping[str, Any] | None:
    """The latest sensor reading in the store (whatever the loop calls its kind)."""
    for kind in store.kinds():
        value = store.value(kind)
        if isinstance(value, Observation):
            return value.data
    return None


def _user(text: str, images: list[dict[str, Any]]) -> dict[str, Any]:
    return {"role": "user", "content": [{"type": "text", "text": text}, *images]}


def _json(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise Unusable("vlm_not_json", f"the reply is not JSON ({e.msg}): {text[:120]!r}") from None


class _VLMComponent(Recorder):
    """Shared: the chat client, call records, and the failure contract."""

    #: InfraFailure code raised when the endpoint fails (the loop's failure mapping routes it; None: the cause's own code)
    unavailable: str | None = None

    def __init__(self, params: VLMParams) -> None:
        super().__init__()
        self.params = params
        self.client = ChatClient(params)
        self.model_name = f"{params.model} @ {params.base_url}"

    def ask(self, system: str, text: str, images: list[dict[str, Any]], schema: dict[str, Any], name: str) -> tuple[str, Any]:
        """One completion (transport retries inside); the raw text and the call summary."""
        if self.params.structured.value == "none":
            text = f"{text}\n\nJSON schema of the reply:\n{json.dumps(schema)}"
        messages = [{"role": "system", "content": system}, _user(text, images)]
        summary = {"schema": name, "prompt": text, "images": len(images)}
        try:
            reply = self.client.complete(messages, schema, name)
        except ChatError as e:
            self.record(summary, reply=e.body or str(e), attempts=getattr(e, "attempts", 1), error=e.code)
            raise InfraFailure(self.unavailable or e.code, f"{e.code}: {e}", cause=e.code, endpoint=self.params.base_url) from None
        return reply.text, (summary, reply)

    def done(self, call: Any, error: str | None = None) -> None:
        """Record a completed call, with the code of what made its reply unusable (if anything)."""
        summary, reply = call
        self.record(summary, reply=reply.text, seconds=reply.seconds, tokens=reply.tokens, attempts=reply.attempts, error=error)

    def ask_until_usable(
        self, system: str, text: str, images: list[dict[str, Any]], schema: dict[str, Any], name: str, parse: Callable[[Any], Any]
    ) -> Any:
        """Ask again (up to ``max_bad_replies``) while replies are unusable; then give up as infra."""
        last = None
        for _ in range(self.params.max_bad_replies):
            raw, call = self.ask(system, text, images, schema, name)
            try:
                value = parse(_json(raw))
            except Unusable as e:
                self.done(call, e.code)
                last = e
                continue
            self.done(call)
            return value
        assert last is not None
        raise InfraFailure(
            self.unavailable or last.code,
            f"{last.code}: {self.params.max_bad_replies} unusable replies in a row; last: {last}",
            cause=last.code,
        )


class VLMScheduler(_VLMComponent):
    """Proposes ``d_t`` from Ψ; the reply schema is the admissible set."""

    def __init__(self, params: VLMParams, compiled: Any) -> None:
        super().__init__(params)
        self.compiled = compiled
        self.bad = 0

    def reset(self, seed: int) -> None:
        """A new episode."""
        self.bad = 0

    def propose(self, view: Any) -> Any:
        """The VLM's decision, a :class:`RejectedReply`, or (after too many bad ones) an InfraFailure."""
        schema = decision_schema(self.compiled, view.admissible)
        text = f"{view.prompt()}\n\nOptions:\n{options_text(schema)}"
        raw, call = self.ask(SCHEDULER_SYSTEM, text, _images(_observation(view.store), self.params.images), schema, DECISION)
        try:
            decision = self._parse(_json(raw))
        except Unusable as e:
            self.done(call, e.code)
            return self._bad(RejectedReply(e.code, str(e)))
        admissible = {d.label() for d in view.admissible}
        if decision.label() not in admissible:
            self.done(call, "vlm_inadmissible")
            return self._bad(decision)  # the guard blocks it with its own code (not_admissible, wrong_phase, …)
        self.done(call)
        self.bad = 0
        return decision

    def _parse(self, data: Any) -> Any:
        if not isinstance(data, dict) or not isinstance(data.get("decision"), dict):
            raise Unusable("vlm_bad_schema", f"expected {{'decision': {{...}}}}, got {json.dumps(data)[:120]}")
        try:
            return decision_from_dict(data["decision"])
        except ValueError as e:
            raise Unusable("vlm_bad_schema", str(e)) from None

    def _bad(self, proposal: Any) -> Any:
        self.bad += 1
        if self.bad >= self.params.max_bad_replies:
            raise InfraFailure("vlm_bad_replies", f"{self.bad} unusable or inadmissible replies in a row", last=repr(proposal)[:200])
        return proposal


class VLMPlanner(_VLMComponent):
    """An ordered subgoal plan from the instruction, the scene's names and the images."""

    unavailable = "planner_unavailable"

    def __init__(self, params: VLMPlannerParams, env: Any) -> None:
        super().__init__(params)
        self.entities = dict(env.entities())
        template = tuple(env.plan_template)
        self.verbs = sorted(set(params.verbs or [Subgoal.parse(t).verb for t in template]))

    def plan(self, instruction: str, template: Sequence[str], observation: Mapping[str, np.ndarray]) -> list[Subgoal]:
        """The VLM's plan (asked again while replies are unusable)."""
        p: VLMPlannerParams = self.params  # type: ignore[assignment]
        lines = [
            f"Task: {instruction}",
            "Scene: " + ", ".join(f"{n} ({k})" for n, k in sorted(self.entities.items())),
            "Verbs: " + ", ".join(self.verbs),
        ]
        if p.template_hint and template:
            lines += ["Reference plan:", *(f"  {i}. {t}" for i, t in enumerate(template))]
        return self.ask_until_usable(
            PLANNER_SYSTEM, "\n".join(lines), _images(observation, p.images), plan_schema(self.verbs), PLAN, self._parse
        )

    def _parse(self, data: Any) -> list[Subgoal]:
        texts = data.get("subgoals") if isinstance(data, dict) else None
        if not isinstance(texts, list) or not texts or not all(isinstance(t, str) and t.strip() for t in texts):
            raise Unusable("vlm_bad_schema", "expected {'subgoals': [non-empty strings]}")
        plan = [Subgoal.parse(t) for t in texts]
        for sg in plan:
            if sg.verb not in self.verbs:
                raise Unusable("vlm_bad_plan", f"subgoal '{sg.text}': unknown verb '{sg.verb}'")
            unknown = [a for a in sg.args if a not in self.entities]
            if unknown:
                raise Unusable("vlm_bad_plan", f"subgoal '{sg.text}' names {unknown}, which the scene lacks")
        return plan


class VLMVerifier(_VLMComponent):
    """A verdict on the active subgoal from the images after the latest chunk."""

    unavailable = "verifier_unavailable"
    needs_world = False

    def __init__(self, params: VLMVerifierParams, routes: tuple[str, ...]) -> None:
        super().__init__(params)
        self.routes = routes
        self.failures = list(params.failures)

    def verify(self, request: Any) -> Verdict:
        """The VLM's verdict (asked again while replies are unusable)."""
        lines = [f"Task: {request.instruction}", "Plan:"]
        lines += [f"  [{'>' if i == request.subgoal_index else ' '}] {i}. {s.text}" for i, s in enumerate(request.plan)]
        lines += [f"Active subgoal: {request.subgoal.text}", f"Chunks executed on it: {request.chunks_on_subgoal}"]
        schema = verdict_schema(self.routes, self.failures)
        return self.ask_until_usable(
            VERIFIER_SYSTEM, "\n".join(lines), _images(request.observation, self.params.images), schema, VERDICT, self._parse
        )

    def _parse(self, data: Any) -> Verdict:
        if not isinstance(data, dict) or data.get("route") not in self.routes or not isinstance(data.get("done"), bool):
            raise Unusable(
                "vlm_bad_schema",
                f"expected {{'route': one of {list(self.routes)}, 'done': bool, 'failure': ...}}, got {json.dumps(data)[:120]}",
            )
        failure = data.get("failure")
        if failure is not None and failure not in self.failures:
            raise Unusable("vlm_bad_schema", f"failure {failure!r} is not one of {self.failures}")
        return Verdict(route=data["route"], done=data["done"], failure=failure)
