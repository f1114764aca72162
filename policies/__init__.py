"""Actors and verifiers behind skills: the scripted expert and the oracle verifier (privileged state).

Imports nothing heavy: ``from policies.expert import ScriptedExpert`` brings in MuJoCo when needed.
"""

import logging

logging.getLogger(__name__).addHandler(logging.NullHandler())
