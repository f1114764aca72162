# dm_control lift_brick: raise the Duplo brick 0.3 m above where it settled.
name: lift_brick
instruction: lift the brick
builtin: lift_brick
plan: [approach brick, descend brick, grasp brick, lift brick]
expert: {lift_height: 0.34}
