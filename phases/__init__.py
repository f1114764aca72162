"""Phase semantics as registered Python: prerequisite / exit-evidence predicates and route effects.

Importing this package registers them (``engine.plugins.load_builtins`` does, explicitly).
"""

from phases import effects, predicates

__all__ = ["effects", "predicates"]
