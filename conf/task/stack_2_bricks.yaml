# dm_control stack_2_bricks: click the green brick onto the fixed red one (studs within 1 mm of holes).
# The studs only click under force: the released brick is pressed down from above (`press`).
name: stack_2_bricks
instruction: stack the green brick on the red brick
builtin: stack_2_bricks
plan: [approach green_brick, descend green_brick, grasp green_brick, lift green_brick,
       carry green_brick to red_brick, lower green_brick onto red_brick, release green_brick, press green_brick,
       retreat]
expert: {lift_height: 0.05, carry_clearance: 0.03, align_yaw: true, press_depth: 0.0045}
