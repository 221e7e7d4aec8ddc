# Case2 (free knee, constant hip height and horizontal speed), conventional actuation: one geared DC motor per joint.
#   legcosim run diagrams/case2_conventional.yaml --set force.F=43 --out runs/c2conv43
include: [parts/legs.yaml, parts/conventional_stance.yaml, parts/conventional_swing.yaml, parts/start_in_motion_conventional.yaml]
params:
  case: 2
