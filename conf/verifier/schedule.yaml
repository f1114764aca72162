# Judges nothing: each subgoal gets a predetermined number of chunks (the no_verify / one_chunk ablations).
# `chunks` are reference counts per verb (the scripted expert's median chunks at H=16 over the task suite);
# with `fill`, the episode's whole budget (max_steps // horizon chunks) is shared out in their proportion.
name: schedule
chunks: {approach: 3, descend: 1, grasp: 2, lift: 2, carry: 3, lower: 1, release: 2, retreat: 2, reach: 3, press: 3}
default: 2
fill: true
horizon: ${actor.horizon}
