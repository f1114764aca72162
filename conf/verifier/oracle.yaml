# Subgoal completion read from physics (privileged state).
name: oracle
max_chunks: 12
patience: 4      # chunks in a row without getting 5 mm closer to the target (or turning toward it) before no_progress
