"""Phase semantics as registered Python: prerequisite / exit-evidence predicates and route effects.

Importing this package registers them (it is an ``embodiedskills.plugins`` entry point, which ``engine.plugins.load_all`` imports).
"""

from phases import effects, predicates

__all__ = ["effects", "predicates"]
