# Judges nothing: each subgoal gets a predetermined number of chunks (the no_verify / one_chunk ablations).
# `chunks` are reference counts per verb (the scripted expert's median chunks, H=16, on the task suite);
# with `fill`, the episode's whole budget (max_steps // horizon chunks) is shared out in their proportion.
name: schedule
chunks: {approach: 3, descend: 2, grasp: 3, lift: 3, carry: 4, lower: 2, release: 2, retreat: 2, reach: 3}
default: 2
fill: true
horizon: ${actor.horizon}
