"""The extra observation and metadata keys our client and ``esk serve`` add to the OpenPI protocol.

OpenPI servers ignore observation keys they do not know, so these ride along safely: a request id that
our server echoes in its reply (so a late reply is never taken for the next request's answer), the
privileged world state for a server that plans on it, and our raw observation for our own actors.
"""

REQUEST_ID = "esk/request_id"
HORIZON = "esk/horizon"
INSTRUCTION = "esk/instruction"
SUBGOAL = "esk/subgoal"
PLAN = "esk/plan"
SUBGOAL_INDEX = "esk/subgoal_index"
CHUNKS_ON_SUBGOAL = "esk/chunks_on_subgoal"
TASK = "esk/task"
ENTITIES = "esk/entities"
WORLD = "esk/world"
OBSERVATION = "esk/observation"

#: metadata keys of ``esk serve`` (``action_dim``/``action_horizon`` are also read from other servers)
META_SERVER = "esk/server"
META_NEEDS_WORLD = "esk/needs_world"
META_NEEDS_OBSERVATION = "esk/needs_observation"
ACTION_DIM = "action_dim"
ACTION_HORIZON = "action_horizon"
