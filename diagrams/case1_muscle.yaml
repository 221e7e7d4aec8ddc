# Case1 (fixed knee, cubic hip x), muscle actuation: monoarticular pairs and biarticular
# muscles, each wire wound by its own DC motor.
#   legcosim run diagrams/case1_muscle.yaml --set force.F=50 --out runs/c1mus50
include: [parts/legs.yaml, parts/muscle_stance.yaml, parts/muscle_swing.yaml]
params:
  case: 1
