"""The oracle verifier: judges the active subgoal from physics (privileged state), calibrated to the
scripted expert's tolerances (:mod:`policies.checks`).

Routes: ``advance`` (done, more subgoals follow), ``finish`` (the last subgoal is done), ``continue``
(progressing), ``recover`` with a failure code (``object_dropped``, ``grasp_failed``, ``misplaced``,
``no_progress``) when another chunk of the same subgoal will not fix things.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from engine.types import Verdict, VerifyRequest
from policies import checks
from policies import geometry as geo

FAILURES = checks.FAILURES


class OracleVerifier:
    """``engine.runtime.components.Verifier`` reading privileged state.

    ``env`` supplies the world when a request carries none and the task's expert heights; a subgoal gets
    ``max_chunks`` chunks before the verdict becomes ``recover`` / ``no_progress``.
    """

    needs_world = True

    def __init__(self, env: Any = None, *, params: geo.Params | None = None, max_chunks: int = 12) -> None:
        self.env = env
        if params is None:
            params = geo.Params(**env.spec.expert.model_dump()) if env is not None else geo.Params()
        self.params = params
        self.max_chunks = int(max_chunks)

    def verify(self, request: VerifyRequest) -> Verdict:
        """The verdict on ``request.subgoal`` given the world after the latest chunk."""
        world = request.world if request.world is not None else self.env.world()
        subgoal, plan, index = request.subgoal, tuple(request.plan), request.subgoal_index
        evidence = _evidence(world, subgoal)
        code = checks.failure(world, subgoal, plan, index)
        if code is not None:
            return Verdict(route="recover", failure=code, evidence=evidence)
        if checks.is_done(world, subgoal, self.params, plan, index):
            last = not plan or index >= len(plan) - 1
            return Verdict(route="finish" if last else "advance", done=True, evidence=evidence)
        if request.chunks_on_subgoal >= self.max_chunks:
            return Verdict(route="recover", failure=checks.NO_PROGRESS, evidence=evidence)
        return Verdict(route="continue", evidence=evidence)


def _evidence(world, subgoal) -> dict[str, Any]:
    """A few JSON-friendly numbers explaining the verdict."""
    out: dict[str, Any] = {"held": world.held, "closure": round(world.closure, 3),
                           "pinch": [round(float(v), 4) for v in world.pinch_pos]}
    obj = subgoal.object
    if obj in world.objects:
        body = world.objects[obj]
        out["object_pos"] = [round(float(v), 4) for v in body.pos]
        out["pinch_to_object"] = round(float(np.linalg.norm(world.pinch_pos - body.pos)), 4)
    return out
