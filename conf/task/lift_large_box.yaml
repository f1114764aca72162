# dm_control lift_large_box: an 18 cm, 1.3 kg box, deliberately too large for a pinch grip.
name: lift_large_box
instruction: lift the large box
builtin: lift_large_box
plan: [approach box, descend box, grasp box, lift box]
expert: {lift_height: 0.34}
