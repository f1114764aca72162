# Memory: a coloured cue lights up for the first 8 control steps (0.32 s), then goes dark; the box must go to
# the zone of the cue's colour. The cue is gone long before the box is carried.
name: cued_zone
max_steps: 320  # room for one re-grasp after a drop (a single pick-and-place takes ~190 steps)
instruction: put the box in the zone whose colour the cue showed
scene:
  props:
    box: {shape: box, size: [0.02, 0.02, 0.02], rgba: [0.9, 0.9, 0.9, 1], mass: 0.05}
  place:
    box: {x: [-0.12, 0.02], y: [-0.15, -0.02]}
  regions:
    red_zone: {center: [-0.13, 0.14, 0.03], half: [0.05, 0.05, 0.03], rgba: [0.9, 0.1, 0.1, 0.35]}
    blue_zone: {center: [0.13, 0.14, 0.03], half: [0.05, 0.05, 0.03], rgba: [0.1, 0.2, 0.9, 0.35]}
memory:
  cue: {alias: cued_zone, choices: [red_zone, blue_zone], visible_steps: 8, pos: [0.0, -0.24, 0.03]}
success:
  all:
    - in_region: [box, cued_zone]
    - not: {held: box}
plan: [approach box, grasp box, lift box, carry box to cued_zone, release box, retreat]
