# Memory: take the box to the zone, then bring it back to where it started. The start place is never drawn
# and the box no longer sits there when it is needed: only the first observation shows it. Two
# pick-and-place segments: max_steps is raised above 250.
name: return_box
instruction: move the box to the green zone, then put it back where it was
max_steps: 500
scene:
  props:
    box: {shape: box, size: [0.02, 0.02, 0.02], rgba: [0.9, 0.9, 0.9, 1], mass: 0.05}
  place:
    box: {x: [-0.15, 0.0], y: [-0.15, 0.0]}
  regions:
    zone: {center: [0.14, 0.12, 0.03], half: [0.05, 0.05, 0.03], rgba: [0.1, 0.8, 0.1, 0.35]}
memory:
  places:
    box_start: {object: box, half: [0.025, 0.025, 0.03]}
success:
  all:
    - visited: [box, zone]
    - in_region: [box, box_start]
    - not: {held: box}
plan: [approach box, grasp box, lift box, carry box to zone, release box,
       approach box, grasp box, lift box, carry box to box_start, release box, retreat]
