# A task written from scratch by a user, in their own config dir (not the package's conf/):
#   esk run --config-dir examples/custom_task/configs task=my_cylinder_to_zone run.episodes=3
# A green cylinder starts at a random place on the right; it must end, standing and released, inside
# the blue zone on the left. Nothing but this YAML file is needed.
name: my_cylinder_to_zone
instruction: put the green cylinder in the blue zone
scene:
  props:
    can: {shape: cylinder, size: [0.018, 0.025], rgba: [0.1, 0.7, 0.2, 1], mass: 0.05}
  place:
    can: {x: [0.02, 0.14], y: [-0.14, 0.0]}
  regions:
    blue_zone: {center: [-0.14, 0.12, 0.03], half: [0.05, 0.05, 0.04], rgba: [0.1, 0.3, 0.9, 0.35]}
success:
  all:
    - in_region: [can, blue_zone]
    - not: {held: can}
plan: [approach can, grasp can, lift can, carry can to blue_zone, release can, retreat]
max_steps: 300
