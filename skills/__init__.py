"""The registered skills of the default loop, one small callable each, declared by contracts in YAML.

Importing this package registers them (it is an ``embodiedskills.plugins`` entry point, which ``engine.plugins.load_all`` imports).
"""

from skills import execute, observe, plan, preflight, recover, verify

__all__ = ["execute", "observe", "plan", "preflight", "recover", "verify"]
