# dm_control place_cradle: put the brick in the sphere cradle on the pedestal, then move the hand away.
name: place_cradle
instruction: place the brick in the cradle
builtin: place_cradle
plan: [approach brick, descend brick, grasp brick, lift brick, carry brick to cradle, lower brick onto cradle,
       release brick, retreat]
expert: {lift_height: 0.05, carry_clearance: 0.03, retreat_height: 0.21}
