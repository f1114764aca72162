# dm_control place_brick: put the brick on the brick held up by the pedestal, then move the hand away.
name: place_brick
instruction: place the brick on top of the pedestal
builtin: place_brick
plan: [approach brick, descend brick, grasp brick, lift brick, carry brick to pedestal, lower brick onto pedestal,
       release brick, retreat]
expert: {lift_height: 0.05, carry_clearance: 0.03, retreat_height: 0.21, align_yaw: true}
