"""Hydra config groups of EmbodiedSkills (an importable package so the installed ``esk`` finds them)."""
