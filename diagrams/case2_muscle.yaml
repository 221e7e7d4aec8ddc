# Case2 (free knee, constant hip height and horizontal speed), muscle actuation: monoarticular pairs and biarticular
# muscles, each wire wound by its own DC motor.
#   legcosim run diagrams/case2_muscle.yaml --set force.F=50 --out runs/c2mus50
include: [parts/legs.yaml, parts/muscle_stance.yaml, parts/muscle_swing.yaml, parts/start_in_motion_muscle.yaml]
params:
  case: 2
