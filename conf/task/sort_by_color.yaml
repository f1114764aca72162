# Sort three objects into the zones of their colours. Three pick-and-place segments: max_steps is raised
# above 250 (16 subgoals).
name: sort_by_color
instruction: put each object in the zone of its colour
max_steps: 800
scene:
  props:
    red_box: {shape: box, size: [0.02, 0.02, 0.02], rgba: [0.9, 0.15, 0.15, 1], mass: 0.05}
    blue_box: {shape: box, size: [0.02, 0.02, 0.02], rgba: [0.15, 0.3, 0.9, 1], mass: 0.05}
    yellow_can: {shape: cylinder, size: [0.02, 0.025], rgba: [0.95, 0.85, 0.1, 1], mass: 0.05}
  place:
    red_box: {x: [0.06, 0.15], y: [-0.15, -0.04]}
    blue_box: {x: [-0.05, 0.04], y: [-0.15, -0.04]}
    yellow_can: {x: [-0.16, -0.08], y: [-0.15, -0.04]}
  regions:
    red_zone: {center: [-0.14, 0.14, 0.03], half: [0.045, 0.045, 0.03], rgba: [0.9, 0.15, 0.15, 0.35]}
    blue_zone: {center: [0.0, 0.16, 0.03], half: [0.045, 0.045, 0.03], rgba: [0.15, 0.3, 0.9, 0.35]}
    yellow_zone: {center: [0.14, 0.14, 0.03], half: [0.045, 0.045, 0.03], rgba: [0.95, 0.85, 0.1, 0.35]}
success:
  all:
    - in_region: [red_box, red_zone]
    - in_region: [blue_box, blue_zone]
    - in_region: [yellow_can, yellow_zone]
    - not: {held: yellow_can}
plan: [approach red_box, grasp red_box, lift red_box, carry red_box to red_zone, release red_box,
       approach blue_box, grasp blue_box, lift blue_box, carry blue_box to blue_zone, release blue_box,
       approach yellow_can, grasp yellow_can, lift yellow_can, carry yellow_can to yellow_zone, release yellow_can,
       retreat]
