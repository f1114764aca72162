# Deterministic: run the phase's skills whose outputs are missing or stale, advance when exit evidence holds.
name: rule
