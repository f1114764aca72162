# Scripted subgoal-conditioned expert: open-loop chunks planned from privileged state.
name: expert
horizon: 16
