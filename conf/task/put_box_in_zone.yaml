# Pick the red box up and leave it inside the green zone.
name: put_box_in_zone
max_steps: 320  # room for one re-grasp after a drop (a single pick-and-place takes ~190 steps)
instruction: put the red box in the green zone
scene:
  props:
    red_box: {shape: box, size: [0.02, 0.02, 0.02], rgba: [0.9, 0.1, 0.1, 1], mass: 0.05}
  place:
    red_box: {x: [-0.15, 0.0], y: [-0.15, 0.05]}
  regions:
    green_zone: {center: [0.15, 0.12, 0.03], half: [0.05, 0.05, 0.03], rgba: [0.1, 0.8, 0.1, 0.35]}
success:
  all:
    - in_region: [red_box, green_zone]
    - not: {held: red_box}
plan: [approach red_box, grasp red_box, lift red_box, carry red_box to green_zone, release red_box, retreat]
