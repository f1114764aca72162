# The oracle with its tolerances widened for suite model D (conf/calibration/learned_suite.yaml says how they
# were chosen). A learned actor's steady offsets are larger than the scripted expert's ~2 mm.
defaults:
  - oracle
  - _self_
tolerances:
  xy: 0.018
  hover_yaw: 0.4
  fine_xy: 0.012
  fine_z: 0.012
  yaw: 0.25
