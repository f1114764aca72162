# dm_control reach_site: bring the pinch site within 5 cm of the target site.
name: reach_site
instruction: move the hand to the red target
builtin: reach_site
plan: [reach target]
