"""The oracle verifier: judges the active subgoal from physics (privileged state), calibrated to the
scripted expert's tolerances (:mod:`policies.checks`).

Routes: ``advance`` (done, more subgoals follow), ``finish`` (the last subgoal is done), ``continue``
(progressing), ``recover`` with a failure code (``object_dropped``, ``grasp_failed``, ``misplaced``,
``no_progress``, ``unreachable``) when another chunk of the same subgoal will not fix things. Progress is
measured per chunk (:mod:`policies.progress`): ``no_progress`` after ``patience`` chunks without getting
closer, ``unreachable`` when the target is out of the arm's reach, both with distance and trend as evidence.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from engine.types import Verdict, VerifyRequest
from policies import checks
from policies import geometry as geo
from policies.progress import UNREACHABLE, ProgressMeter
from policies.tolerances import Tolerances

FAILURES = (*checks.FAILURES, UNREACHABLE)


class OracleVerifier:
    """``engine.runtime.components.Verifier`` reading privileged state.

    ``env`` supplies the world when a request carries none and the task's expert heights; a subgoal gets
    ``max_chunks`` chunks before the verdict becomes ``recover`` / ``no_progress``. ``tolerances`` (the
    ``verifier.tolerances`` config) replaces the checks' defaults (:class:`policies.tolerances.Tolerances`).
    """

    needs_world = True

    def __init__(
        self,
        env: Any = None,
        *,
        params: geo.Params | None = None,
        max_chunks: int = 12,
        patience: int = 4,
        tolerances: Tolerances | Mapping[str, float] | None = None,
    ) -> None:
        self.env = env
        if params is None:
            params = geo.Params(**env.spec.expert.model_dump()) if env is not None else geo.Params()
        if tolerances is not None:
            tol = tolerances if isinstance(tolerances, Tolerances) else Tolerances(**dict(tolerances))
            params = dataclasses.replace(params, tol=tol)
        self.params = params
        self.max_chunks = int(max_chunks)
        self.progress = ProgressMeter(patience=patience, reach=_reach(env))

    def reset(self, seed: int) -> None:
        """New episode: progress starts over."""
        del seed
        self.progress.reset()

    def verify(self, request: VerifyRequest) -> Verdict:
        """The verdict on ``request.subgoal`` given the world after the latest chunk."""
        world = request.world if request.world is not None else self.env.world()
        subgoal, plan, index = request.subgoal, tuple(request.plan), request.subgoal_index
        evidence = _evidence(world, subgoal)
        code = checks.failure(world, subgoal, plan, index, self.params.tol)
        if code is not None:
            return Verdict(route="recover", failure=code, evidence=evidence)
        if checks.is_done(world, subgoal, self.params, plan, index):
            last = not plan or index >= len(plan) - 1
            return Verdict(route="finish" if last else "advance", done=True, evidence=evidence)
        stuck, progress = self.progress.update(world, subgoal, self.params, index, request.chunks_on_subgoal)
        evidence.update(progress)
        if stuck is not None:
            return Verdict(route="recover", failure=stuck, evidence=evidence)
        if request.chunks_on_subgoal >= self.max_chunks:
            return Verdict(
                route="recover",
                failure=checks.NO_PROGRESS,
                evidence={**evidence, "chunks": request.chunks_on_subgoal, "max_chunks": self.max_chunks},
            )
        return Verdict(route="continue", evidence=evidence)


def _reach(env: Any) -> Any:
    """IK on the env's own model, when it has one (the dm_control adapter)."""
    robot = getattr(env, "robot_model", None)
    if robot is None:
        return None
    from envs.reach import ReachSolver

    return ReachSolver(robot())


def _evidence(world, subgoal) -> dict[str, Any]:
    """A few JSON-friendly numbers explaining the verdict."""
    out: dict[str, Any] = {"held": world.held, "closure": round(world.closure, 3), "pinch": [round(float(v), 4) for v in world.pinch_pos]}
    obj = subgoal.object
    if obj in world.objects:
        body = world.objects[obj]
        out["object_pos"] = [round(float(v), 4) for v in body.pos]
        out["pinch_to_object"] = round(float(np.linalg.norm(world.pinch_pos - body.pos)), 4)
    return out
