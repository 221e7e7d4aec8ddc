# Case1 (fixed knee, cubic hip x), conventional actuation: one geared DC motor per joint.
#   legcosim run diagrams/case1_conventional.yaml --set force.F=43 --out runs/c1conv43
include: [parts/legs.yaml, parts/conventional_stance.yaml, parts/conventional_swing.yaml]
params:
  case: 1
