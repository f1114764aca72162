"""Registrations of the remote components (the ``embodiedskills.plugins`` entry point ``remote``).

Factories import the network code only when called, so ``esk check`` with ``actor=openpi`` or
``scheduler=vlm`` validates the config without importing websockets.
"""

from __future__ import annotations

from typing import Any

from engine import ACTORS, PLANNERS, SCHEDULERS, VERIFIERS
from remote.params import OpenPIParams, VLMParams, VLMPlannerParams, VLMVerifierParams

#: Routes the VLM verifier may answer (each must be one the loop's verify skill may request).
VLM_VERIFIER_ROUTES = ("advance", "continue", "recover", "finish")


@ACTORS.register("openpi", params=OpenPIParams)
def make_openpi(params: OpenPIParams, env: Any) -> Any:
    """A policy server behind the OpenPI websocket protocol."""
    from remote.openpi import OpenPIActor

    return OpenPIActor(params, env.action_spec.dim)


@SCHEDULERS.register("vlm", params=VLMParams)
def make_vlm_scheduler(params: VLMParams, compiled: Any, seed: int) -> Any:
    """Decisions from a VLM, constrained by a JSON schema generated from the compiled contract."""
    from remote.vlm import VLMScheduler

    return VLMScheduler(params, compiled)


@PLANNERS.register("vlm", params=VLMPlannerParams)
def make_vlm_planner(params: VLMPlannerParams, env: Any) -> Any:
    """A subgoal plan from a VLM."""
    from remote.vlm import VLMPlanner

    return VLMPlanner(params, env)


@VERIFIERS.register("vlm", params=VLMVerifierParams, routes=VLM_VERIFIER_ROUTES)
def make_vlm_verifier(params: VLMVerifierParams, env: Any) -> Any:
    """Subgoal verdicts from a VLM looking at the latest images."""
    from remote.vlm import VLMVerifier

    return VLMVerifier(params, VLM_VERIFIER_ROUTES)
