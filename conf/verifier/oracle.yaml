# Subgoal completion read from physics (privileged state).
name: oracle
max_chunks: 12
patience: 4      # chunks in a row without getting 5 mm closer to the target (or turning toward it) before no_progress
# How close is close enough (m, rad, m/s). The defaults fit the scripted expert (~2 mm precise); a learned
# actor's steady offsets are larger: calibrate these for the actor used, on training seeds only.
tolerances:
  xy: 0.012              # approach: pinch to the hover pose, horizontally
  z: 0.015               # approach: pinch to the hover pose, vertically; retreat: to retreat height
  yaw: 0.15              # descend: hand to the grasp orientation
  hover_yaw: 0.3         # approach: hand to the grasp orientation at the hover pose
  fine_xy: 0.008         # descend: pinch to the grasp pose; carry / lower: object over its target
  fine_z: 0.008          # descend: pinch to the grasp height; lower: object at its resting height
  rest_speed: 0.05       # release / place: an object slower than this rests
  settled_fingers: 0.6   # grasp: fingers slower than this (rad/s) have stopped closing
