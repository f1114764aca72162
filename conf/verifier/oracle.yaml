# Subgoal completion read from physics (privileged state).
name: oracle
max_chunks: 12
