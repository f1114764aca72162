"""Remote components: actors behind the OpenPI websocket protocol, our own policy server (``esk serve``),
and VLM scheduler, planner and verifier over an OpenAI-compatible chat endpoint.

The engine never imports this package (it imports the network libraries); its components register through
the ``embodiedskills.plugins`` entry point (:mod:`remote.plugins`) and the verb through
``embodiedskills.commands``. Every network call is recorded in the trace as a ``model_call`` event.
"""
