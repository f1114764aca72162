# Stack the red box on the blue box.
name: stack_two_boxes
max_steps: 320  # room for one re-grasp after a drop (a single pick-and-place takes ~190 steps)
instruction: put the red box on top of the blue box
scene:
  props:
    red_box: {shape: box, size: [0.02, 0.02, 0.02], rgba: [0.9, 0.15, 0.15, 1], mass: 0.05}
    blue_box: {shape: box, size: [0.025, 0.025, 0.02], rgba: [0.15, 0.3, 0.9, 1], mass: 0.1}
  place:
    red_box: {x: [-0.15, -0.05], y: [-0.12, 0.05]}
    blue_box: {x: [0.05, 0.15], y: [-0.12, 0.05]}
success:
  all:
    - on_top_of: [red_box, blue_box]
    - not: {held: red_box}
plan: [approach red_box, grasp red_box, lift red_box, carry red_box to blue_box, lower red_box onto blue_box,
       release red_box, retreat]
expert: {align_yaw: true}
