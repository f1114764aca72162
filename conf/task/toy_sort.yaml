# Toy world (env=toy): sort two discs into two zones.
world: toy
name: toy_sort
instruction: put the red disc in the red zone and the blue disc in the blue zone
objects: {red_disc: [0.3, 0.2], blue_disc: [0.3, -0.2]}
regions: {red_zone: {center: [-0.3, 0.3]}, blue_zone: {center: [-0.3, -0.3]}}
success: {red_disc: red_zone, blue_disc: blue_zone}
plan:
  - approach red_disc
  - grasp red_disc
  - carry red_disc to red_zone
  - release red_disc
  - approach blue_disc
  - grasp blue_disc
  - carry blue_disc to blue_zone
  - release blue_disc
max_steps: 300
