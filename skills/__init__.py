"""The registered skills of the default loop, one small callable each, declared by contracts in YAML.

Importing this package registers them (``engine.plugins.load_builtins`` does, explicitly).
"""

from skills import execute, observe, plan, preflight, recover, verify

__all__ = ["execute", "observe", "plan", "preflight", "recover", "verify"]
