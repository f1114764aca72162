# Toy world (env=toy): carry one disc into a zone.
world: toy
name: toy_pick
instruction: put the red disc in the green zone
objects: {red_disc: [0.3, 0.2]}
regions: {green_zone: {center: [-0.3, 0.3]}}
success: {red_disc: green_zone}
plan: [approach red_disc, grasp red_disc, carry red_disc to green_zone, release red_disc, retreat red_disc]
max_steps: 200
