# Put the box into the open bin (a fixed container with 5 cm walls).
name: box_in_bin
max_steps: 320  # room for one re-grasp after a drop (a single pick-and-place takes ~190 steps)
instruction: put the box in the bin
scene:
  props:
    box: {shape: box, size: [0.02, 0.02, 0.02], rgba: [0.9, 0.5, 0.1, 1], mass: 0.05}
    bin: {shape: bin, size: [0.055, 0.055, 0.05], wall: 0.008, rgba: [0.55, 0.55, 0.6, 1]}
  place:
    box: {x: [-0.15, -0.02], y: [-0.15, 0.0]}
    bin: {x: [0.08, 0.13], y: [0.02, 0.12]}
success:
  all:
    - in_region: [box, bin]
    - not: {held: box}
plan: [approach box, grasp box, lift box, carry box to bin, lower box into bin, release box, retreat]
