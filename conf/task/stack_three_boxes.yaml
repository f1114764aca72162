# Build a three-box tower: red on blue, then green on red. Two pick-and-place segments, so max_steps is
# raised above dm_control's 250 (13 subgoals at 16-step chunks need ~300 steps).
name: stack_three_boxes
instruction: stack the red box on the blue box, then the green box on the red box
max_steps: 500
scene:
  props:
    blue_box: {shape: box, size: [0.025, 0.025, 0.02], rgba: [0.15, 0.3, 0.9, 1], mass: 0.1}
    red_box: {shape: box, size: [0.02, 0.02, 0.02], rgba: [0.9, 0.15, 0.15, 1], mass: 0.05}
    green_box: {shape: box, size: [0.02, 0.02, 0.02], rgba: [0.15, 0.8, 0.2, 1], mass: 0.05}
  place:
    blue_box: {x: [0.05, 0.14], y: [-0.05, 0.08]}
    red_box: {x: [-0.15, -0.06], y: [0.0, 0.12]}
    green_box: {x: [-0.15, -0.04], y: [-0.15, -0.06]}
success:
  all:
    - on_top_of: [red_box, blue_box]
    - on_top_of: [green_box, red_box]
    - not: {held: green_box}
plan: [approach red_box, grasp red_box, lift red_box, carry red_box to blue_box, lower red_box onto blue_box,
       release red_box, approach green_box, grasp green_box, lift green_box, carry green_box to red_box,
       lower green_box onto red_box, release green_box, retreat]
expert: {align_yaw: true}
