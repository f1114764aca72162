# dm_control manipulation (Jaco arm + hand). Features observations by default.
name: dm_control
vision: false         # add camera images (front_close) to observations
image_size: 84
render_quality: fast  # fast: no shadows, reflections or multisampling (~10x cheaper); default: dm_control's
cameras: [front_close]  # with vision; also front_far, top_down, left_close, right_close (added to the arena)
prop_features: null   # object and region poses in the observations; null: true for features, false with vision
